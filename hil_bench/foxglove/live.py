"""``hil-bench demo --realtime --foxglove [HOST:PORT]``: the demo's bus served live.

The real-time demo runs the controller and the emulator in this process; their frames
reach the recorder through the run's bus tap (:func:`hil_bench.hil.run.run_hil`'s
listener). :func:`start_live` adds the live bridge beside the recorder as
:class:`~firmware_py.foxglove.relay.BridgeProcess`: the tap only writes each frame to a
non-blocking pipe to the bridge's own process (at niceness 10, the console's), which
converts and serves it, so the loop never waits for the conversion; a frame the pipe has
no room for is dropped and counted (:func:`live_figures`).
"""

from __future__ import annotations

from typing import Any

import can

from firmware_py.config.typed import ConfigError

__all__ = ["Tee", "start_live", "live_figures", "LIVE_NICE"]

#: the bridge thread's niceness (the console's and ``firmware-py bridge``'s default)
LIVE_NICE = 10


class Tee(can.Listener):
    """Every frame to each of ``listeners`` in turn."""

    def __init__(self, *listeners: can.Listener) -> None:
        self.listeners = listeners

    def on_message_received(self, msg: can.Message) -> None:
        for listener in self.listeners:
            listener.on_message_received(msg)

    def stop(self) -> None:
        for listener in self.listeners:
            listener.stop()


def start_live(address: str, scenario: Any) -> Any:
    """The bridge process serving ``scenario``'s bus at ``address`` (``HOST:PORT``).

    Raises
    ------
    ConfigError
        ``address`` is not HOST:PORT, or the server cannot listen there.
    """
    from firmware_py.foxglove.bridge import parse_address
    from firmware_py.foxglove.relay import BridgeProcess
    from hil_bench.foxglove.export import Setup, geometry_of

    try:
        host, port = parse_address(address)
        setup = Setup(getattr(scenario, "bus", None), getattr(scenario, "drives", None),
                      geometry_of(scenario.model))
        return BridgeProcess(host, port, setup, nice=LIVE_NICE)
    except (ValueError, OSError) as exc:
        raise ConfigError(f"--foxglove: {exc}") from exc


def live_figures(live: Any, address: str) -> dict[str, Any]:
    """What the bridge did: where it served, frames served, frames dropped."""
    host, _, _ = address.rpartition(":")
    return {"address": f"ws://{host or '127.0.0.1'}:{live.port}", "frames": live.frames,
            "dropped": live.dropped}
