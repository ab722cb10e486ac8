"""Regenerate the samples that hold protocol frames: ``python tests/data/traces/make_samples.py``.

Two lock-step periods (500 Hz, steps 5000 and 5001 at virtual time 10.000 s and
10.002 s) built with the protocol's own encoder (:class:`can_protocol.Sender`: the
current DBC layout, valid CRCs and alive counters):

* ``python_can.{asc,blf,csv,log}``: twelve frames (rx and tx) written by python-can's
  writers, so that the reader tests compare every format with one expectation;
* ``asc_bad_line.asc``: the ASC one with one line python-can's reader cannot read;
* ``candump_L.log``: both periods, a motor status and one frame of every other kind
  (extended, remote with and without a length, CAN FD, error) in candump ``-L`` format,
  written here line by line as can-utils' ``lib.c`` prints them.

The output is the same bytes on every run: timestamps are integer microseconds, the ASC
header carries the measurement start instead of the time of writing, and the local time
python-can puts in it is UTC.  The other candump samples are written by hand.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import can

import can_protocol as cp

HERE = Path(__file__).resolve().parent

BASE_S = 1702540800  # 2023-12-14 08:00:00 UTC
PERIOD_US = 2000
FIRST_STEP = 5000  # virtual time = step * period: 10.000 s
CFG = cp.BusConfig()

# Physical values of the two periods (the second 2 ms later on the same motion), on the
# DBC's scale grid so that they decode to these numbers.
ENCODER_M0 = ((0.2, 1.5), (0.2032, 1.5))  # q1 [rad], q1' [rad/s]
ENCODER_M1 = ((-0.35, -0.8), (-0.3516, -0.8))
GYRO = ((0.0495, -0.1199, 0.3003), (0.0517, -0.1177, 0.3003))  # [rad/s]
ACCEL = ((0.12, -0.05, 9.81), (0.125, -0.05, 9.805))  # [m/s^2]
TORQUE = ((0.35, -0.42), (0.361, -0.415))  # joint 1, joint 2 [N m]

# Bus offsets [us] of the frames of a period from its start: sensors, then the step that
# releases the controller, then its answer (torques, step done).
OFFSETS_US = ((0, 105, 230, 351, 470, 902, 1010, 1120),
              (0, 104, 229, 350, 471, 905, 1012, 1121))


def _stamp(us: int) -> float:
    return BASE_S + us * 1e-6


def lockstep_frames() -> list[tuple[int, can.Message]]:
    """(offset [us], frame) of the two periods, bus order; tx = the controller's frames."""
    bench = cp.Sender(CFG, own_node=CFG.bench)
    ctrl = cp.Sender(CFG, own_node=CFG.controller)
    m0, m1 = CFG.motors
    out = []
    for p in range(2):
        k = FIRST_STEP + p
        start = p * PERIOD_US
        rx = [bench.encoder(m0, *ENCODER_M0[p]), bench.encoder(m1, *ENCODER_M1[p]),
              bench.imu_gyro(*GYRO[p]), bench.imu_accel(*ACCEL[p]),
              bench.step(k, k * PERIOD_US)]
        tx = [ctrl.torque_cmd(m0, TORQUE[p][0]), ctrl.torque_cmd(m1, TORQUE[p][1]),
              ctrl.step_done(k)]
        for offset, msg, is_rx in zip(OFFSETS_US[p], rx + tx, [True] * 5 + [False] * 3,
                                      strict=True):
            us = start + offset
            out.append((us, can.Message(timestamp=_stamp(us), arbitration_id=msg.arbitration_id,
                                        is_extended_id=False, data=bytes(msg.data),
                                        is_rx=is_rx, channel=0)))
    return out


def sample_messages() -> list[can.Message]:
    """Twelve frames: the first period, the encoders of the second, an extended ID and a
    remote frame (the python-can samples)."""
    frames = lockstep_frames()
    out = [msg for _, msg in frames[:10]]
    out.append(can.Message(timestamp=_stamp(3600), arbitration_id=0x12345678,
                           is_extended_id=True, data=bytes.fromhex("DEADBEEF"), channel=0))
    out.append(can.Message(timestamp=_stamp(3700), arbitration_id=0x123, is_extended_id=False,
                           is_remote_frame=True, dlc=4, channel=0))
    return out


def candump_L_lines() -> list[str]:
    """The ``candump -L`` sample: both periods, a motor status, then the other kinds."""
    status = cp.Sender(CFG, own_node=CFG.bench).motor_status(
        CFG.motors[0], cp.MotorState.ARMED, cp.MotorFault.NONE, 0.35, 2.5, 24.0)
    frames = [(us, msg.arbitration_id, bytes(msg.data)) for us, msg in lockstep_frames()]
    frames.append((3500, status.arbitration_id, bytes(status.data)))
    lines = [f"({BASE_S + us // 1_000_000}.{us % 1_000_000:06d}) vcan0 "
             f"{fid:03X}#{data.hex().upper()}" for us, fid, data in frames]
    lines += [
        f"({BASE_S}.003600) vcan0 12345678#DEADBEEF",  # extended ID: 8 hex digits
        f"({BASE_S}.003700) vcan0 123#R",  # remote frame without a length
        f"({BASE_S}.003800) vcan0 123#R4",  # remote frame of length 4
        f"({BASE_S}.003900) vcan0 2A1##1000102030405060708090A0B",  # FD, BRS, 12 bytes
        f"({BASE_S}.004000) vcan0 20000080#0000000000000000",  # error frame (bus error)
    ]
    return lines


def _write_python_can(path: Path) -> None:
    with can.Logger(str(path)) as writer:
        for msg in sample_messages():
            writer.on_message_received(msg)
    if path.suffix == ".asc":
        # ASCWriter dates the file by the time of writing: date it by the measurement start
        lines = path.read_text().splitlines(keepends=True)
        assert lines[0].startswith("date ") and lines[3].startswith("Begin Triggerblock ")
        lines[0] = "date " + lines[3][len("Begin Triggerblock "):]
        path.write_text("".join(lines))


def asc_with_a_bad_line(asc_text: str) -> str:
    """``asc_bad_line.asc``: the ASC sample with lines of the format that carry no frame (a
    comment, bus statistics, a chip status) and one bad line: the step frame's line
    without its direction, which python-can's reader passes over without a word."""
    out = []
    for line in asc_text.splitlines(keepends=True):
        if " 1C5 " in line:
            assert " Rx " in line
            line = line.replace(" Rx ", "    ")
        out.append(line)
        if line.startswith("Begin Triggerblock"):
            out.append("// one bad line below: the step frame without its direction\n")
        if " 201 " in line:
            out.append(" 0.001500 1  Statistic: D 10 R 0 XD 0 XR 0 E 0 O 0 B 1.02%\n")
            out.append(" 0.001600 CAN 1 Status:chip status error active\n")
    return "".join(out)


def main() -> None:
    os.environ["TZ"] = "UTC"  # ASCWriter prints the measurement start in local time
    time.tzset()
    for suffix in (".asc", ".blf", ".csv", ".log"):
        _write_python_can(HERE / f"python_can{suffix}")
    (HERE / "candump_L.log").write_text("\n".join(candump_L_lines()) + "\n")
    asc = (HERE / "python_can.asc").read_text()
    (HERE / "asc_bad_line.asc").write_text(asc_with_a_bad_line(asc))


if __name__ == "__main__":
    main()
