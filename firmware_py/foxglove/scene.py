"""The robot in 3D as Foxglove well-known messages: transforms and scene primitives.

Frames: ``world`` (the plane, z up) -> ``shell`` (the shell's centre at (u_b, v_b, R),
rotated by its body-to-world quaternion) -> ``pendulum`` (rotated by
``Ry(q1) Rx(q2)``: the pendulum's mass centre is at (0, 0, -l) in it, as
``rho = Ry(q1) Rx(q2) (0, 0, -l)`` of the model, shared/MODEL.md section 2). The true
state of a demo run has its own ``shell_true`` -> ``pendulum_true``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from foxglove.messages import (
    Color,
    CylinderPrimitive,
    FrameTransform,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector3,
)

__all__ = ["Geometry", "stamp", "shell_transform", "pendulum_transform", "robot_entities",
           "path_entity", "fix_entity", "scene"]

_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
_ORIGIN = Vector3(x=0.0, y=0.0, z=0.0)


@dataclass(frozen=True)
class Geometry:
    """Sizes of the drawn robot [m]: shell radius, pendulum length (pivot to mass centre)."""

    radius: float = 0.2
    pendulum_length: float = 0.15


def stamp(t: float) -> Timestamp:
    """A bus time [s] as a Foxglove timestamp (negative times clamp to 0)."""
    ns = max(int(round(t * 1e9)), 0)
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def shell_transform(t: float, child: str, x: float, y: float, radius: float,
                    quat_wxyz: Sequence[float], parent: str = "world") -> FrameTransform:
    """``parent`` -> shell frame ``child``: centre at (x, y, radius), attitude ``quat``."""
    w, qx, qy, qz = (float(v) for v in quat_wxyz)
    norm = math.sqrt(w * w + qx * qx + qy * qy + qz * qz) or 1.0
    return FrameTransform(
        timestamp=stamp(t), parent_frame_id=parent, child_frame_id=child,
        translation=Vector3(x=float(x), y=float(y), z=float(radius)),
        rotation=Quaternion(x=qx / norm, y=qy / norm, z=qz / norm, w=w / norm))


def pendulum_transform(t: float, parent: str, child: str, q1: float, q2: float
                       ) -> FrameTransform:
    """Shell -> pendulum: the rotation ``Ry(q1) Rx(q2)`` about the shell's centre."""
    c1, s1 = math.cos(q1 / 2), math.sin(q1 / 2)
    c2, s2 = math.cos(q2 / 2), math.sin(q2 / 2)
    # (c1 + s1 j)(c2 + s2 i) = c1 c2 + c1 s2 i + s1 c2 j - s1 s2 k
    return FrameTransform(timestamp=stamp(t), parent_frame_id=parent, child_frame_id=child,
                          translation=_ORIGIN,
                          rotation=Quaternion(x=c1 * s2, y=s1 * c2, z=-s1 * s2, w=c1 * c2))


def _color(r: float, g: float, b: float, a: float) -> Color:
    return Color(r=r, g=g, b=b, a=a)


def robot_entities(t: float, geometry: Geometry, shell_frame: str, pendulum_frame: str,
                   prefix: str, alpha: float = 0.35) -> list[SceneEntity]:
    """The shell (a translucent sphere) and the pendulum (a rod from the centre and a bob),
    locked to their frames, so one message draws them wherever the transforms go."""
    r, l = geometry.radius, geometry.pendulum_length
    shell = SceneEntity(
        timestamp=stamp(t), frame_id=shell_frame, id=f"{prefix}shell", frame_locked=True,
        spheres=[SpherePrimitive(pose=Pose(position=_ORIGIN, orientation=_IDENTITY),
                                 size=Vector3(x=2 * r, y=2 * r, z=2 * r),
                                 color=_color(0.3, 0.6, 0.9, alpha))],
        # a meridian line shows the shell's rotation, which a plain sphere cannot
        lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip,
                             pose=Pose(position=_ORIGIN, orientation=_IDENTITY),
                             thickness=0.005, scale_invariant=False,
                             points=[Point3(x=r * math.sin(a), y=0.0, z=r * math.cos(a))
                                     for a in (k * math.pi / 12 for k in range(25))],
                             color=_color(1.0, 1.0, 1.0, 0.9))])
    bob = 0.25 * r
    pendulum = SceneEntity(
        timestamp=stamp(t), frame_id=pendulum_frame, id=f"{prefix}pendulum", frame_locked=True,
        cylinders=[CylinderPrimitive(
            pose=Pose(position=Vector3(x=0.0, y=0.0, z=-l / 2), orientation=_IDENTITY),
            size=Vector3(x=0.02, y=0.02, z=l), bottom_scale=1.0, top_scale=1.0,
            color=_color(0.8, 0.8, 0.8, 1.0))],
        spheres=[SpherePrimitive(
            pose=Pose(position=Vector3(x=0.0, y=0.0, z=-l), orientation=_IDENTITY),
            size=Vector3(x=bob, y=bob, z=bob), color=_color(0.95, 0.45, 0.1, 1.0))])
    return [shell, pendulum]


def path_entity(t: float, entity_id: str, points: Sequence[tuple[float, float]],
                rgba: tuple[float, float, float, float], z: float = 0.0) -> SceneEntity:
    """A line on the plane through ``points`` (world frame)."""
    return SceneEntity(
        timestamp=stamp(t), frame_id="world", id=entity_id,
        lines=[LinePrimitive(type=LinePrimitiveLineType.LineStrip,
                             pose=Pose(position=_ORIGIN, orientation=_IDENTITY),
                             thickness=0.01, scale_invariant=False,
                             points=[Point3(x=float(x), y=float(y), z=z) for x, y in points],
                             color=_color(*rgba))])


def fix_entity(t: float, index: int, x: float, y: float, std_m: float) -> SceneEntity:
    """One position fix: a small flat disc on the plane, its diameter twice the fix's std."""
    d = max(2.0 * std_m, 0.01)
    return SceneEntity(
        timestamp=stamp(t), frame_id="world", id=f"fix{index}",
        spheres=[SpherePrimitive(
            pose=Pose(position=Vector3(x=float(x), y=float(y), z=0.0), orientation=_IDENTITY),
            size=Vector3(x=d, y=d, z=0.002), color=_color(0.2, 0.9, 0.2, 0.8))])


def scene(entities: list[SceneEntity]) -> SceneUpdate:
    """A SceneUpdate of ``entities``."""
    return SceneUpdate(deletions=[], entities=entities)
