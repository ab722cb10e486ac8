"""CAN traces: read (candump, python-can, ours), summarise, decode, plot and replay.

Recording lives in :mod:`can_protocol.recording` (both processes attach it).
See docs/traces.md.
"""

from hil_bench.trace.decode import decode_trace, load_dbc, write_csv
from hil_bench.trace.frames import ParseIssue, Trace
from hil_bench.trace.player import play_to_bus
from hil_bench.trace.readers import (
    TraceFormatError,
    read_trace,
    read_traces,
    require_frames,
    rotated_parts,
)
from hil_bench.trace.replay import ReplayResult, replay_into_controller
from hil_bench.trace.replay_report import format_replay
from hil_bench.trace.summary import format_summary, summarize

__all__ = [
    "Trace", "ParseIssue", "read_trace", "read_traces", "rotated_parts", "TraceFormatError",
    "require_frames",
    "decode_trace", "load_dbc", "write_csv", "summarize", "format_summary",
    "replay_into_controller", "ReplayResult", "format_replay", "play_to_bus",
]
