"""The demo's ``run.mcap`` and ``hil-bench trace export`` read back with the ``mcap``
package: a channel per DBC message with the project decoder's values, every frame once
on the raw channel, logs of the state changes, finite transforms at the control rate,
time order per channel, payloads valid against their schemas, the layout's topics."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np
import pytest

from firmware_py.foxglove import topics as tp
from hil_bench.cli import main as cli_main
from hil_bench.foxglove.layout import LAYOUT_PATH, build_layout, layout_topics
from hil_bench.scenario import scenario_path
from hil_bench.trace.decode import decode_trace, load_dbc
from hil_bench.trace.readers import read_trace
from tests.foxglove_io.conftest import SCENARIO
from tests.foxglove_io.helpers import file_order_log_times, read_mcap


def _trace(demo_run: tuple[Path, dict[str, Any]]) -> Any:
    return read_trace(demo_run[0] / "trace.log")


def test_a_channel_per_dbc_message_of_the_run_with_the_dbc_signals(demo_run, demo_channels
                                                                     ) -> None:
    decoded = decode_trace(_trace(demo_run))
    assert {"TorqueCmd_M0", "Encoder_M1", "ImuGyro", "ControllerStatus", "Step"} <= set(decoded)
    db = load_dbc()
    for name in decoded:
        ch = demo_channels[tp.message_topic(name)]
        assert (ch.schema_name, ch.schema_encoding) == (f"sphere.{name}", "jsonschema")
        props = ch.schema["properties"]
        for sig in db.get_message_by_name(name).signals:
            assert props[sig.name]["type"] == "number"
            assert props[sig.name].get("unit", "") == (sig.unit or "")
            assert props[sig.name]["dbcMinimum"] == sig.minimum
            assert props[sig.name]["dbcMaximum"] == sig.maximum
    # no channel for a message the run did not send
    sent = {tp.message_topic(n) for n in decoded}
    assert {t for t in demo_channels if t.startswith("/can/") and t != tp.RAW} == sent


def test_decoded_values_are_the_project_decoders_and_every_frame_passed_the_receiver(
        demo_run, demo_channels) -> None:
    decoded = decode_trace(_trace(demo_run))
    for name, dm in decoded.items():
        rows = demo_channels[tp.message_topic(name)].messages
        assert len(rows) == dm.rows.size, name
        assert [r["t"] for r in rows] == pytest.approx(dm.t.tolist(), abs=1e-9)
        for sig, values in dm.signals.items():
            np.testing.assert_array_equal([r[sig] for r in rows], values, err_msg=name)
        assert {r["integrity"] for r in rows} == {"ok"}, name
    status = demo_channels[tp.message_topic("ControllerStatus")].messages
    assert {"READY", "RUNNING"} <= {r["State_name"] for r in status}


def test_every_frame_once_on_the_raw_channel_in_time_order(demo_run, demo_channels) -> None:
    trace = _trace(demo_run)
    raw = demo_channels[tp.RAW].messages
    assert len(raw) == len(trace)
    assert [r["id"] for r in raw] == trace.arbitration_id.tolist()
    assert [r["data"] for r in raw] == [trace.payload(i).hex().upper()
                                        for i in range(len(trace))]
    assert [r["dlc"] for r in raw] == trace.dlc.tolist()
    assert not any(r["is_fd"] or r["extended"] for r in raw)


def test_log_times_do_not_go_back_on_any_channel(demo_run) -> None:
    stored = file_order_log_times(demo_run[0] / "run.mcap")
    assert len(stored) >= 20
    for topic, times in stored.items():
        assert all(b >= a for a, b in zip(times, times[1:], strict=False)), topic


def test_logs_name_the_controllers_state_changes_and_the_commands(demo_channels) -> None:
    logs = demo_channels[tp.LOG]
    assert logs.schema_name == "foxglove.Log" and logs.schema_encoding == "protobuf"
    texts = [m.message for m in logs.messages]
    assert "controller READY" in texts and "controller RUNNING" in texts
    assert texts.index("controller READY") < texts.index("controller RUNNING")
    assert "ARM to the controller" in texts
    # each motor controller's state change once (not again from the drive adapter)
    assert texts.count("motor node 2 ARMED") == texts.count("motor node 3 ARMED") == 1
    assert {m.name for m in logs.messages} >= {"controller", "operator", "motors"}


def _transforms(channels: dict[str, Any], child: str) -> list[Any]:
    return [m for m in channels[tp.TF].messages if m.child_frame_id == child]


def test_shell_and_pendulum_transforms_at_the_control_rate_and_finite(demo_run, demo_channels
                                                                      ) -> None:
    m = demo_run[1]
    shell = _transforms(demo_channels, tp.SHELL)
    true = _transforms(demo_channels, tp.SHELL_TRUE)
    pendulum = _transforms(demo_channels, tp.PENDULUM)
    assert len(shell) == len(true) == m["control_periods"] - 1 >= 390
    encoders = len(demo_channels[tp.message_topic("Encoder_M1")].messages)
    assert len(pendulum) == encoders
    for tf in shell + true + pendulum + _transforms(demo_channels, tp.PENDULUM_TRUE):
        values = [tf.translation.x, tf.translation.y, tf.translation.z, tf.rotation.x,
                  tf.rotation.y, tf.rotation.z, tf.rotation.w]
        assert all(math.isfinite(v) for v in values)
        assert math.isclose(sum(v * v for v in values[3:]), 1.0, rel_tol=1e-9)
    assert {tf.parent_frame_id for tf in shell + true} == {tp.WORLD}
    assert {tf.parent_frame_id for tf in pendulum} == {tp.SHELL}
    # the centre of the true shell is at its radius above the plane
    assert {round(tf.translation.z, 9) for tf in true} == {0.2}
    stamps = [tf.timestamp.seconds + tf.timestamp.nanos * 1e-9 for tf in shell]
    assert np.diff(stamps) == pytest.approx(0.002, abs=1e-9)


def test_scene_draws_the_robot_paths_and_the_tracking_channel(demo_channels) -> None:
    robot = demo_channels[tp.ROBOT].messages
    assert robot and {e.id for e in robot[0].entities} == {"shell", "pendulum", "true_shell",
                                                          "true_pendulum"}
    shell = next(e for e in robot[0].entities if e.id == "shell")
    assert shell.frame_locked and shell.spheres[0].size.x == pytest.approx(0.4)
    paths = demo_channels[tp.PATHS].messages[-1]
    lines = {e.id: e.lines[0] for e in paths.entities}
    assert set(lines) == {"reference_path", "estimated_path", "true_path"}
    assert all(len(line.points) >= 2 for line in lines.values())
    fixes = demo_channels[tp.FIXES].messages
    sent = len(demo_channels[tp.message_topic("PositionFix")].messages)
    assert len(fixes) == sent >= 20
    assert all(len(u.entities) == 1 and u.entities[0].frame_id == tp.WORLD for u in fixes)
    tracking = demo_channels[tp.TRACKING].messages
    assert all(r["error_true"] is not None and r["estimation_error"] is not None
               for r in tracking)


def test_every_json_payload_validates_against_its_channels_schema(demo_channels) -> None:
    checked = 0
    for ch in demo_channels.values():
        if ch.schema_encoding != "jsonschema":
            continue
        validator = jsonschema.Draft202012Validator(ch.schema)
        jsonschema.Draft202012Validator.check_schema(ch.schema)
        for row in ch.messages:
            validator.validate(row)
            checked += 1
    assert checked > 3000
    bad = dict(demo_channels[tp.JOINTS].messages[0], q1="x")
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.Draft202012Validator(demo_channels[tp.JOINTS].schema).validate(bad)


def test_the_shipped_layout_is_the_built_one_and_names_only_exported_topics(demo_channels
                                                                            ) -> None:
    layout = json.loads(LAYOUT_PATH.read_text())
    assert layout == build_layout()
    referenced = layout_topics(layout)
    assert {tp.LOG, tp.ROBOT, tp.JOINTS, tp.TRACKING} <= referenced
    assert referenced <= set(demo_channels), referenced - set(demo_channels)
    follow = layout["configById"]["3D!robot"]["followTf"]
    assert follow in {m.child_frame_id for m in demo_channels[tp.TF].messages}


def test_export_with_the_scenario_replays_the_estimate_the_run_had(demo_run, demo_channels,
                                                                    tmp_path, capsys) -> None:
    scenario = scenario_path(SCENARIO)
    out = tmp_path / "replayed.mcap"
    rc = cli_main.main(["trace", "export", str(demo_run[0] / "trace.log"), "--mcap", str(out),
                        "--config", str(scenario)])
    assert rc == 0 and "estimate samples" in capsys.readouterr().out
    replayed = read_mcap(out)
    assert tp.TRUTH not in replayed                  # a plain trace has no true state
    # lock-step replay is bit-exact: the same estimate at the same bus times
    run = {round(r["t"], 6): (r["x"], r["y"], r["q1"])
           for r in demo_channels[tp.ESTIMATE].messages}
    again = {round(r["t"], 6): (r["x"], r["y"], r["q1"]) for r in replayed[tp.ESTIMATE].messages}
    assert len(run) >= 390 and set(run) <= set(again)
    assert all(again[t] == v for t, v in run.items())
    assert len(replayed[tp.RAW].messages) == len(demo_channels[tp.RAW].messages)


def test_export_without_config_has_the_bus_channels_only(demo_run, tmp_path) -> None:
    out = tmp_path / "plain.mcap"
    assert cli_main.main(["trace", "export", str(demo_run[0] / "trace.log"),
                          "--mcap", str(out)]) == 0
    channels = read_mcap(out)
    assert tp.ESTIMATE not in channels and tp.TRUTH not in channels
    assert {tp.RAW, tp.LOG, tp.JOINTS, tp.ROBOT} <= set(channels)
    assert {m.child_frame_id for m in channels[tp.TF].messages} == {tp.PENDULUM}


@pytest.mark.parametrize("content", [None, b"", b"\x00\xff garbage \x13\n" * 50],
                         ids=["missing", "empty", "garbage"])
def test_bad_trace_is_a_one_line_error_and_exit_2(tmp_path, capsys, content) -> None:
    trace = tmp_path / "bad.log"
    if content is not None:
        trace.write_bytes(content)
    out = tmp_path / "out.mcap"
    assert cli_main.main(["trace", "export", str(trace), "--mcap", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hil-bench trace export: error:")
    assert not out.exists()


@pytest.mark.parametrize("family", ["odrive", "moteus"])
def test_a_drive_familys_run_has_its_drive_channels_and_the_joints(tmp_path, family) -> None:
    from can_protocol.recording import open_recorder
    from hil_bench.hil.demo import write_run_mcap
    from hil_bench.hil.run import run_hil
    from hil_bench.scenario import load_scenario

    scenario = load_scenario(scenario_path(f"hil_demo_{family}"))
    trace = tmp_path / "trace.log"
    with open_recorder(trace) as recorder:
        res = run_hil(scenario, duration_s=0.3, noise=False, listener=recorder)
    write_run_mcap(res, scenario, trace, tmp_path / "run.mcap")
    channels = read_mcap(tmp_path / "run.mcap")
    assert len(channels[tp.RAW].messages) == len(read_trace(trace))
    drive = {t for t in channels if t.startswith("/can/Axis") or t.startswith(tp.MOTEUS)}
    expected = ({"/can/Axis1_Heartbeat", "/can/Axis3_Get_Encoder_Estimates",
                 "/can/Axis3_Set_Input_Torque"} if family == "odrive" else
                {f"{tp.MOTEUS}{j}/{k}" for j in (0, 1) for k in ("reply", "command")})
    assert expected <= drive
    joints = channels[tp.JOINTS].messages
    assert len(joints) >= 140 and all(r["q1"] is not None for r in joints[5:])
    assert any("CLOSED_LOOP_CONTROL" in m.message or "POSITION" in m.message
               for m in channels[tp.LOG].messages)
    true_q = [r["q1"] for r in channels[tp.TRUTH].messages]
    # the drives' joint angles follow the plant's (gear, direction and zero applied)
    assert abs(joints[-1]["q1"] - true_q[-1]) < 0.01
