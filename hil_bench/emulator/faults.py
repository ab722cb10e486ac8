"""Fault injection on the emulator's outgoing frames (``[faults]`` table or ``--fault``).

Each frame the emulated robot sends belongs to a stream (``imu``, ``encoder``,
``motor_status``). Active events act on it in this order: ``stop_answering`` and
``drop_stream`` drop it, ``drop_frames`` drops it with probability ``fraction`` (seeded),
``freeze_counter`` re-stamps the counter the stream had when the fault started (with a
valid CRC, so only the counter check can see it), ``nan_value`` / ``out_of_range``
replace the signal values (integer signals cannot carry a NaN: a NaN reading goes out
as the most negative raw code, the usual "invalid" marker, which is outside every
signal's range), ``corrupt_crc`` flips the CRC byte, ``delay_frames`` holds the frame
back by ``delay_s``. Pure: time comes in as arguments.
"""

from __future__ import annotations

import can
import numpy as np

import can_protocol as cp
from hil_bench.emulator.config import FaultEvent, FaultsConfig

__all__ = ["FaultInjector"]

_SIGNALS = {cp.Function.IMU_GYRO: 3, cp.Function.IMU_ACCEL: 3, cp.Function.ENCODER: 2,
            cp.Function.IMU_MAG: 3}


class FaultInjector:
    """Applies the active events of a :class:`FaultsConfig` to outgoing frames.

    Parameters
    ----------
    faults : the events and the seed of the random drops.
    bus : identifier layout, to know each frame's function and node.
    """

    def __init__(self, faults: FaultsConfig | None, bus: cp.BusConfig) -> None:
        self.events: tuple[FaultEvent, ...] = faults.events if faults else ()
        self.bus = bus
        self._rng = np.random.default_rng(faults.seed if faults else 0)
        self._frozen: dict[tuple[int, int], int] = {}
        self._delayed: list[tuple[float, int, can.Message]] = []
        self._seq = 0
        self.dropped = 0
        self.mutated = 0

    def silent(self, t: float) -> bool:
        """Whether the robot stopped answering at ``t`` (motor drives ignore commands)."""
        if not self.events:
            return False
        return any(e.kind == "stop_answering" and e.active(t) for e in self.events)

    def process(self, stream: str, msg: can.Message, t: float) -> can.Message | None:
        """The frame as it goes out at ``t`` (possibly changed), or None (dropped/delayed)."""
        if not self.events:
            return msg
        active = [e for e in self.events if e.active(t) and e.hits(stream)]
        key = (msg.arbitration_id, 0)
        if not any(e.kind == "freeze_counter" for e in active):
            self._frozen.pop(key, None)
        if not active:
            return msg
        kinds = {e.kind: e for e in active}
        if "stop_answering" in kinds or "drop_stream" in kinds:
            self.dropped += 1
            return None
        if "drop_frames" in kinds and self._rng.random() < kinds["drop_frames"].fraction:
            self.dropped += 1
            return None
        split = cp.split_frame_id(self.bus, msg.arbitration_id)
        data = bytearray(msg.data)
        if "freeze_counter" in kinds and split is not None:
            frozen = self._frozen.setdefault(key, data[1] & 0x0F)
            data[1] = (data[1] & 0xF0) | frozen
            data[0] = cp.e2e_crc(bytes(data), cp.data_id(*split))
        if ("nan_value" in kinds or "out_of_range" in kinds) and split is not None:
            data = self._bad_values(split, data, "nan_value" in kinds)
        if "corrupt_crc" in kinds:
            data[0] ^= 0xFF
        if bytes(data) != bytes(msg.data):
            self.mutated += 1
            msg = can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                              is_extended_id=False, dlc=len(data), data=bytes(data))
        if "delay_frames" in kinds:
            self._seq += 1
            self._delayed.append((t + kinds["delay_frames"].delay_s, self._seq, msg))
            return None
        return msg

    def due(self, t: float) -> list[can.Message]:
        """Delayed frames whose time has come, in their original order."""
        if not self._delayed:
            return []
        ready = sorted((d for d in self._delayed if d[0] <= t + 1e-12), key=lambda d: d[:2])
        self._delayed = [d for d in self._delayed if d[0] > t + 1e-12]
        return [m for _, _, m in ready]

    def _bad_values(self, split: tuple[cp.Function, int], data: bytearray,
                    nan: bool) -> bytearray:
        function, node = split
        n = _SIGNALS.get(function)
        if n is None:
            return data
        frame = cp.decode_payload(function, node, bytes(data))
        fields = list(frame)
        # value fields are the last n of the tuple; a NaN reading is sent as the most
        # negative raw code, an out-of-range one as the most positive
        fields[-n:] = [-1e9 if nan else 1e9] * n
        payload = bytearray(cp.encode_payload(type(frame)(*fields), check=False))
        payload[0] = cp.e2e_crc(bytes(payload), cp.data_id(function, node))
        return payload
