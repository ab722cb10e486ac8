"""The bus served live to Foxglove over its WebSocket protocol (``firmware-py bridge``).

A passive listener on the bus, like the console: it sends nothing on the bus, and
serves the channels of :class:`~firmware_py.foxglove.convert.BusChannels`, the same the
MCAP exporter writes, so the shipped layout opens on a file and on the live robot alike.
The server binds to 127.0.0.1 unless told otherwise; from a laptop, forward the port
over SSH (docs/foxglove.md). Every channel is advertised at the start. The channels that
come from the controller's estimate or the emulator (``/robot/estimate``, ``/robot/true``,
``/robot/tracking``) are not on the bus and are not served.
"""

from __future__ import annotations

import threading

import can
import foxglove

from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import BusChannels
from firmware_py.foxglove.setup import Setup
from firmware_py.foxglove.sink import ChannelSink

__all__ = ["Bridge", "parse_address"]

#: channels that are not made from bus frames
_NOT_ON_THE_BUS = frozenset((tp.ESTIMATE, tp.TRUTH, tp.TRACKING))


def parse_address(text: str) -> tuple[str, int]:
    """``HOST:PORT`` (or ``:PORT``, host 127.0.0.1) as (host, port).

    Raises
    ------
    ValueError
        No port, or a port outside 0..65535 (0: any free port).
    """
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not 0 <= int(port) <= 65535:
        raise ValueError(f"--foxglove {text!r} is not HOST:PORT")
    return (host.strip("[]") or "127.0.0.1"), int(port)


class Bridge(can.Listener):
    """Frames from a python-can notifier to a Foxglove WebSocket server.

    Parameters
    ----------
    host, port : where the server listens (port 0: any free port, see :attr:`port`);
    setup : node ids, drives and sizes (:func:`~firmware_py.foxglove.setup.load_setup`).
    """

    def __init__(self, host: str = "127.0.0.1", port: int = 8765,
                 setup: Setup | None = None) -> None:
        setup = setup or Setup()
        self.channels = BusChannels(setup.bus, setup.drives, setup.geometry)
        self.context = foxglove.Context()
        specs = {t: s for t, s in self.channels.specs.items() if t not in _NOT_ON_THE_BUS}
        self.sink = ChannelSink(self.context, specs)
        self.sink.advertise()
        self.server = foxglove.start_server(name="sphere-hil bus", host=host, port=port,
                                            context=self.context)
        self.lock = threading.Lock()
        self.frames = 0
        self.error: BaseException | None = None

    @property
    def port(self) -> int:
        """The port the server listens on."""
        return int(self.server.port)

    def on_message_received(self, msg: can.Message) -> None:
        with self.lock:
            self.frames += 1
            self.sink.write(self.channels.feed(msg))

    def on_error(self, exc: Exception) -> None:
        self.error = exc

    def stop(self) -> None:
        """Stop the server (its clients see the channels go)."""
        self.sink.close()
        self.server.stop()
