"""Write a trace as an MCAP file for Foxglove: ``hil-bench trace export`` and the demo's
``run.mcap``.

Every frame goes through :class:`firmware_py.foxglove.convert.BusChannels` (the same
conversion the live bridge serves); the robot's pose, which the bus does not carry, is
interleaved by time from :class:`RobotSamples`: the demo's sampled run (estimate, true
state, reference), or, given the scenario file, the controller's own estimate got by
replaying the trace into a fresh controller core (:func:`replayed_samples`, the
estimator and reference of the configuration given). The frames come one at a time
(:func:`hil_bench.foxglove.stream.stream_frames` reads the files a block at a time; the
replay needs the trace in memory) and the messages are written as they are made, so
the exporter holds one block's frames and the writer no more than an MCAP chunk. The
frames are checked and decoded by the project's receiver and formatted from templates
(:mod:`firmware_py.foxglove.rows`, as the live bridge does); the tests check the values
against ``hil-bench trace decode``'s own numpy decoder.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import can
import foxglove
import numpy as np
from foxglove.mcap import MCAPWriteOptions

from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import BusChannels
from firmware_py.foxglove.robot import RobotStates
from firmware_py.foxglove.rows import stamp_texts
from firmware_py.foxglove.setup import Setup, geometry_of, load_setup
from firmware_py.foxglove.sink import ChannelSink
from hil_bench.foxglove.stream import trace_frames
from hil_bench.trace.frames import Trace

__all__ = ["RobotSamples", "ExportResult", "export_mcap", "replayed_samples", "load_setup",
           "Setup", "geometry_of"]


@dataclass(frozen=True)
class RobotSamples:
    """The robot's state at bus times ``t`` (n,) [s]: ``estimate`` (n, 12), ``true``
    (n, 13), ``reference`` (n, >= 2); any of the three may be None."""

    t: np.ndarray
    estimate: np.ndarray | None = None
    true: np.ndarray | None = None
    reference: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class ExportResult:
    """An export: the file, frames read, messages written per topic, pose samples."""

    path: Path
    frames: int
    messages: dict[str, int]
    samples: int


def replayed_samples(trace: Trace, config_path: str | os.PathLike[str]) -> RobotSamples:
    """The controller's estimate and reference at every tick of a replay of ``trace``
    into a fresh core of ``config_path`` (lock-step traces are replayed bit-exactly,
    see :mod:`hil_bench.trace.replay`); ticks before the law first ran are left out."""
    from hil_bench.trace.controller import load_core_factory
    from hil_bench.trace.replay import replay_into_controller

    core: Any = load_core_factory(config_path)()
    ts: list[float] = []
    est: list[np.ndarray] = []
    ref: list[np.ndarray] = []
    reference = getattr(core.law, "reference", None)

    def on_tick(now: float, _frames: list[Any]) -> None:
        if core.state not in ("running", "holding"):
            return
        ts.append(now)
        est.append(core.meas.copy())
        if reference is not None:
            ref.append(np.asarray(reference.at(max(core.law_time, 0.0)), dtype=float)[:2])

    replay_into_controller(trace, core, on_tick=on_tick)
    return RobotSamples(np.asarray(ts), np.asarray(est).reshape(-1, 12),
                        reference=np.asarray(ref).reshape(-1, 2) if ref else None)


def export_mcap(trace: Trace | Iterable[can.Message], out: str | os.PathLike[str], *,
                setup: Setup | None = None, samples: RobotSamples | None = None
                ) -> ExportResult:
    """Write ``trace`` (a trace in memory or frames as they are read, e.g.
    :func:`~hil_bench.foxglove.stream.stream_frames`) and ``samples`` to the MCAP file
    ``out`` (replaced if it exists).

    Messages are written in the frames' order, each sample before the first frame
    stamped after it; log times are the bus's own stamps.
    """
    setup = setup or Setup()
    truth = samples is not None and samples.true is not None
    channels = BusChannels(setup.bus, setup.drives, setup.geometry, truth=truth)
    robot = RobotStates(setup.geometry)
    context = foxglove.Context()
    path = Path(out)
    try:
        # zstd chunks compressed on the writing thread: helper threads only add their
        # overhead to the CPU time on a machine whose cores are busy anyway
        writer = foxglove.open_mcap(path, allow_overwrite=True, context=context,
                                    writer_options=MCAPWriteOptions(compression_threads=0))
    except Exception as exc:  # the SDK raises its own error types for the file system
        raise OSError(f"cannot write {path}: {exc}") from exc
    sink = ChannelSink(context, channels.specs)
    n = len(samples) if samples is not None else 0
    st = samples.t.tolist() if samples is not None else []
    k = 0
    t_last = 0.0
    frames = 0
    try:
        write, log_of, counts, logs = sink.write, sink.log_of, sink.counts, sink.logs
        feed, pending = channels.feed_frame, channels.pending
        log_raw = log_of(tp.RAW)
        for block in _blocks(trace_frames(trace) if isinstance(trace, Trace) else trace):
            # the raw rows and log times of a block at once; the rest frame by frame, as
            # the receiver's and the controller's state go
            stamps = [m.timestamp for m in block]
            texts = stamp_texts(stamps)
            for msg, t, lt, text, raw in zip(block, stamps, _log_times(stamps), texts,
                                             channels.raw_rows(block, texts), strict=True):
                while k < n and st[k] <= t:
                    write(_sample(robot, samples, k))
                    k += 1
                log_raw(raw, lt)
                decoded = feed(msg, t, lt, text)
                if decoded is not None:
                    topic, row = decoded
                    (logs.get(topic) or log_of(topic))(row, lt)
                    counts[topic] += 1
                if pending:
                    write(pending)
                    pending.clear()
            frames += len(block)
            counts[tp.RAW] += len(block)
            t_last = stamps[-1]
        while k < n:
            write(_sample(robot, samples, k))
            t_last = max(t_last, st[k])
            k += 1
        write(robot.paths(t_last))
    finally:
        writer.close()
    return ExportResult(path, frames, dict(sink.counts), n)


def _blocks(frames: Iterable[Any], size: int = 4096) -> Iterator[list[Any]]:
    """``frames`` in lists of ``size`` (the last one shorter)."""
    it = iter(frames)
    while block := list(itertools.islice(it, size)):
        yield block


def _log_times(stamps: list[float]) -> list[int]:
    """:func:`~firmware_py.foxglove.convert.ns` of every stamp (the same rounding)."""
    return np.maximum(np.rint(np.asarray(stamps, dtype=float) * 1e9), 0.0).astype(
        np.int64).tolist()


def _sample(robot: RobotStates, s: RobotSamples, k: int) -> list[Any]:
    return robot.feed(float(s.t[k]),
                      None if s.estimate is None else s.estimate[k],
                      None if s.true is None else s.true[k],
                      None if s.reference is None else s.reference[k])
