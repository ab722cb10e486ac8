"""Human-readable report of a replay into a controller (:class:`ReplayResult`)."""

from __future__ import annotations

from hil_bench.trace.replay_result import FrameSide, ReplayResult

__all__ = ["format_replay"]


def _fmt_side(side: FrameSide | None) -> str:
    if side is None:
        return "(nothing sent)"
    sigs = ", ".join(f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in side.signals.items())
    return f"0x{side.arbitration_id:03X} [{side.data_hex}] {sigs}"


def format_replay(r: ReplayResult) -> str:
    """A human-readable report of a :class:`ReplayResult`."""
    verdict = ("BIT-EXACT" if r.bit_exact else "DIVERGED" if r.recorded
               else "NOTHING COMPARED (no compared frame in the trace)")
    lines = [f"replay ({r.mode}): {verdict}",
             f"  ticks {r.ticks}, input frames {r.inputs}, compared {r.compared}, "
             f"matched {r.matched}, mismatched {r.mismatched}, missing {r.missing}, "
             f"extra {r.extra}" + (f" (+{r.cut_at_end} after the end of the recording)"
                                   if r.cut_at_end else ""),
             f"  replayed {r.span_s:.3f} s of trace in {r.wall_s:.3f} s ({r.speed:.1f}x real time)",
             f"  final controller state {r.final_state}"
             + (f" ({r.final_fault_reason})" if r.final_fault_reason else "")]
    idle = 0
    for name, s in r.per_message.items():
        if not any(s.values()):
            idle += 1  # a command the run never used (e.g. an ODrive's Reboot)
            continue
        lines.append(f"  {name}: compared {s['compared']}, mismatched {s['mismatched']}, "
                     f"missing {s['missing']}, extra {s['extra']}")
    if idle:
        lines.append(f"  ({idle} more compared frame ids neither recorded nor sent)")
    if r.first is not None:
        d = r.first
        step = f", step {d.step_index}" if d.step_index is not None else ""
        lines += [
            "first divergence:",
            f"  frame {d.message} #{d.ordinal} (trace row {d.trace_index}) at t={d.time_s:.6f} s;"
            f" controller tick at {d.tick_time_s:.6f} s{step}",
            f"  recorded: {_fmt_side(d.recorded)}",
            f"  produced: {_fmt_side(d.produced)}",
            f"  controller state {d.state}" + (f" ({d.fault_reason})" if d.fault_reason else "")
            + f"; {d.matched_before} compared frames matched before it",
        ]
    if r.max_abs_diff:
        lines.append("largest differences: " + ", ".join(
            f"{k} {v:.6g}" for k, v in sorted(r.max_abs_diff.items())))
    if r.last_mismatch_time_s is not None:
        lines.append(f"last mismatch at t={r.last_mismatch_time_s:.6f} s")
    return "\n".join(lines)
