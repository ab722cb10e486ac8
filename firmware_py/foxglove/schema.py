"""JSON schemas of the JSON-encoded channels: one per DBC message, and the fixed ones.

A DBC message's schema has one number per signal (its unit, comment and DBC range as
``description``, ``unit``, ``dbcMinimum`` and ``dbcMaximum``: annotations, not limits, so a
frame whose raw value lies outside the DBC's range still validates and says so), a
``<Signal>_name`` string for signals with a value table, and the fields every decoded
frame carries: ``t`` (bus time [s]), ``integrity`` (``ok`` or the receiver's reject
reason), ``accepted`` and ``direction``.
"""

from __future__ import annotations

from typing import Any

import cantools

__all__ = ["dbc_message_schema", "schema_name", "RAW_SCHEMA", "JOINTS_SCHEMA", "JSON_SCHEMAS",
           "CONTROLLER_SCHEMA", "MOTEUS_SCHEMA", "STATE_SCHEMA", "TRACKING_SCHEMA",
           "number", "obj"]

_STR = {"type": "string"}
_BOOL = {"type": "boolean"}


def number(description: str, unit: str = "", nullable: bool = False) -> dict[str, Any]:
    """A number property (``null`` allowed when ``nullable``: a value not known yet)."""
    out: dict[str, Any] = {"type": ["number", "null"] if nullable else "number",
                           "description": description}
    if unit:
        out["unit"] = unit
    return out


def obj(title: str, properties: dict[str, Any], required: tuple[str, ...] = ("t",)
        ) -> dict[str, Any]:
    """An object schema (draft 2020-12)."""
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title,
            "type": "object", "properties": properties, "required": list(required)}


_FRAME_FIELDS: dict[str, Any] = {
    "t": number("bus time of the frame", "s"),
    "integrity": {"type": "string", "description": "ok, or why the receiver rejected the frame "
                  "(crc, counter_repeat, counter_jump, dlc, out_of_range, unknown_id, ...)"},
    "accepted": {"type": "boolean", "description": "the receiver accepted the frame"},
    "direction": {"type": "string", "enum": ["rx", "tx", ""]},
}


def schema_name(message_name: str, namespace: str = "sphere") -> str:
    """The schema name of a DBC message's channel, e.g. ``sphere.TorqueCmd_M0``."""
    return f"{namespace}.{message_name}"


def dbc_message_schema(message: cantools.database.can.Message,
                       namespace: str = "sphere") -> dict[str, Any]:
    """The JSON schema of a DBC message's decoded frames (see the module docstring)."""
    props: dict[str, Any] = dict(_FRAME_FIELDS)
    for sig in message.signals:
        text = (sig.comment or "").strip()
        prop = number(text or sig.name, sig.unit or "")
        if sig.minimum is not None:
            prop["dbcMinimum"] = float(sig.minimum)
        if sig.maximum is not None:
            prop["dbcMaximum"] = float(sig.maximum)
        props[sig.name] = prop
        if sig.choices:
            names = sorted({str(v) for v in sig.choices.values()})
            props[f"{sig.name}_name"] = {"type": "string", "description": f"{sig.name} by name "
                                         f"(one of {', '.join(names)}, or the number)"}
    props["decode_error"] = {"type": "string", "description": "why the payload did not decode"}
    schema = obj(schema_name(message.name, namespace), props, ("t", "integrity", "accepted"))
    schema["description"] = (message.comment or "").strip() + (
        f" Frame id 0x{message.frame_id:X}, {message.length} bytes.")
    return schema


RAW_SCHEMA = obj("sphere.RawFrame", {
    "t": number("bus time of the frame", "s"),
    "id": {"type": "integer", "description": "arbitration id"},
    "id_hex": _STR,
    "extended": _BOOL, "remote": _BOOL, "error": _BOOL, "is_fd": _BOOL,
    "dlc": {"type": "integer"},
    "data": {"type": "string", "description": "payload, hex"},
    "direction": {"type": "string", "enum": ["rx", "tx", ""]},
    "channel": _STR,
}, ("t", "id", "dlc", "data"))

JOINTS_SCHEMA = obj("sphere.Joints", {
    "t": number("bus time", "s"),
    **{f"q{j}": number(f"joint {j} angle (pendulum angle q{j})", "rad", True) for j in (1, 2)},
    **{f"tau_cmd{j}": number(f"joint {j} torque commanded by the controller", "N.m", True)
       for j in (1, 2)},
    **{f"tau_applied{j}": number(f"joint {j} torque the drive reports", "N.m", True)
       for j in (1, 2)},
})

CONTROLLER_SCHEMA = obj("sphere.ControllerState", {
    "t": number("bus time", "s"),
    "state": {"type": "string", "description": "controller state by name"},
    "state_code": {"type": "integer"},
    "running": _BOOL,
    "fault": {"type": "string", "description": "latched fault with its detail, '' for none"},
    "degraded": _BOOL,
    "overruns": {"type": "integer"}, "frames_rejected": {"type": "integer"},
})

MOTEUS_SCHEMA = obj("sphere.MoteusFrame", {
    "t": number("bus time", "s"),
    "kind": {"type": "string", "enum": ["reply", "command"]},
    "mode": {"type": "string"}, "fault": {"type": "string"},
    "position": number("servo position (motor side)", "rev", True),
    "velocity": number("servo velocity (motor side)", "rev/s", True),
    "torque": number("servo torque (motor side)", "N.m", True),
    "command": {"type": "string", "description": "what a command frame asks for"},
    "feedforward_torque": number("feed-forward torque of a command (motor side)", "N.m", True),
})

STATE_SCHEMA = obj("sphere.RobotState", {
    "t": number("bus time", "s"),
    "x": number("shell centre x (contact point u_b)", "m", True),
    "y": number("shell centre y (contact point v_b)", "m", True),
    "qw": number("shell attitude, body to world", "", True),
    "qx": number("", "", True), "qy": number("", "", True), "qz": number("", "", True),
    "wx": number("shell angular velocity, world frame", "rad/s", True),
    "wy": number("", "rad/s", True), "wz": number("", "rad/s", True),
    "q1": number("pendulum angle q1", "rad", True), "q2": number("pendulum angle q2", "rad",
                                                                   True),
    "dq1": number("", "rad/s", True), "dq2": number("", "rad/s", True),
    "speed": number("shell centre speed", "m/s", True),
})

TRACKING_SCHEMA = obj("sphere.Tracking", {
    "t": number("bus time", "s"),
    "ref_x": number("reference position x", "m", True),
    "ref_y": number("reference position y", "m", True),
    "error_estimate": number("|reference - estimate|: the error the controller sees", "m", True),
    "error_true": number("|reference - true position| (demo only)", "m", True),
    "estimation_error": number("|estimate - true position| (demo only)", "m", True),
    "attitude_error": number("angle between estimated and true attitude (demo only)", "rad",
                             True),
    "omega_error": number("|omega estimate - omega true| (demo only)", "rad/s", True),
})

#: the fixed JSON channels that are not a DBC message's, by topic
JSON_SCHEMAS: dict[str, dict[str, Any]] = {
    "/can/raw": RAW_SCHEMA, "/robot/joints": JOINTS_SCHEMA,
    "/controller/status": CONTROLLER_SCHEMA, "/robot/estimate": STATE_SCHEMA,
    "/robot/true": STATE_SCHEMA, "/robot/tracking": TRACKING_SCHEMA,
}
