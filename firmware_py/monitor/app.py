"""The Textual dashboard of ``firmware-py monitor``.

Screen updates run on a Textual timer (``refresh_s``, late ticks skipped); each takes one
snapshot of the model from the listener and redraws the panels from it. The bus reader
is a python-can Notifier thread (:mod:`.listener`), so the screen never holds up a
frame. Command keys are priority bindings: they act whatever has the focus, and no
dialog ever stands before them. The plots are one ``Static`` holding one text per update
(:func:`~firmware_py.monitor.render.plots_panel`: a label line and a bar line per plot,
the samples averaged to the panel's width in numpy), not a ``Sparkline`` widget per plot:
a Sparkline colours every column on its own, and those thousand style changes per update
were most of the console's CPU time in the compositor and the terminal driver.

The E-stop key does not wait for the event loop: the driver hands every key event to
``send_message`` (from its input thread on a terminal, from the test pilot headless),
and the console wraps that method so that an E-stop key sends the E-stop frame right
there, before the event is queued behind a screen update (a full redraw takes tens of
milliseconds on a loaded machine). The key's binding stays as the fallback for a
driver that does not pass through ``send_message``. While the console runs, its process
hands the interpreter lock on every 2 ms instead of Python's 5 ms, so that the thread of
a key press and the bus reader wait less behind a redraw.
"""

from __future__ import annotations

import sys
import time
from collections import deque

import can
from rich.text import Text
from textual import events
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal
from textual.css.query import NoMatches
from textual.message import Message
from textual.widgets import Footer

from can_protocol.collector import freeze_heap
from firmware_py.monitor import render
from firmware_py.monitor.commands import CommandPort
from firmware_py.monitor.listener import ModelListener
from firmware_py.monitor.model import Snapshot
from firmware_py.monitor.panel import TextPanel

__all__ = ["MonitorApp", "PLOTS", "ESTOP_KEYS"]

ESTOP_KEYS = frozenset({"space", "e"})
_SWITCH_INTERVAL_S = 0.002
_PLOT_WIDTH = 100          # columns of a plot before the panel has its size

#: (label, unit, how to take the series from a snapshot)
PLOTS = (
    ("torque cmd 0", "N m", lambda s: s.torque_cmd[0]),
    ("torque cmd 1", "N m", lambda s: s.torque_cmd[1]),
    ("torque applied 0", "N m", lambda s: s.torque_applied[0]),
    ("torque applied 1", "N m", lambda s: s.torque_applied[1]),
    ("pendulum angle 0", "rad", lambda s: s.angle[0]),
    ("pendulum angle 1", "rad", lambda s: s.angle[1]),
    ("shell rate |w|", "rad/s", lambda s: s.shell_rate),
)


class EstopFailed(Message):
    """The E-stop frame could not be sent (posted from the key's thread)."""


class MonitorApp(App):
    """The console: ``listener`` feeds the model; ``port`` sends commands (None: a
    replayed trace, commands off)."""

    TITLE = "sphere-hil monitor"
    CSS = """
    Screen { layout: vertical; }
    #top { height: 8; }
    #controller { width: 3fr; border: round $primary; padding: 0 1; }
    #commands { width: 2fr; border: round $error; padding: 0 1; }
    #middle { height: 20; }
    #streams { width: 1fr; border: round $primary; padding: 0 1; }
    #drives { width: 1fr; border: round $primary; padding: 0 1; }
    #plots { height: 16; border: round $primary; padding: 0 1; }
    #bottom { height: 1fr; min-height: 8; }
    #top > TextPanel, #middle > TextPanel, #bottom > TextPanel { height: 100%; }
    #estimator { width: 1fr; border: round $primary; padding: 0 1; }
    #history { width: 1fr; border: round $primary; padding: 0 1; }
    """
    BINDINGS = [
        Binding("space", "command('estop')", "E-STOP", priority=True),
        Binding("e", "command('estop')", "E-STOP", show=False, priority=True),
        Binding("a", "command('arm')", "arm", priority=True),
        Binding("d", "command('disarm')", "disarm", priority=True),
        Binding("c", "command('clear')", "clear", priority=True),
        Binding("r", "command('release')", "release", priority=True),
        Binding("q", "quit", "quit", priority=True),
    ]

    def __init__(self, listener: ModelListener, port: CommandPort | None = None,
                 refresh_s: float = 0.25, source: str = "") -> None:
        super().__init__()
        self.listener = listener
        self.port = port
        self.refresh_s = refresh_s
        self.source = source
        #: (wall time at the start of a screen update, state, fault) of recent updates
        self.refresh_log: deque[tuple[float, str, str]] = deque(maxlen=10000)
        self.sent: list[tuple[str, float]] = []
        self._panels: dict[str, TextPanel] = {}
        self._error_shown = False

    def compose(self) -> ComposeResult:
        with Horizontal(id="top"):
            yield TextPanel(id="controller")
            yield TextPanel(id="commands")
        with Horizontal(id="middle"):
            yield TextPanel(id="streams")
            yield TextPanel(id="drives")
        yield TextPanel(id="plots")
        with Horizontal(id="bottom"):
            yield TextPanel(id="estimator")
            yield TextPanel(id="history")
        yield Footer()

    def on_mount(self) -> None:
        self.sub_title = self.source
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(_SWITCH_INTERVAL_S)
        self._panels = {p.id: p for p in self.query(TextPanel)}
        self._hook_estop()
        self.update_panels()
        self.set_interval(self.refresh_s, self.update_panels)
        # once the screen is built: later collector passes walk only what came after
        # (can_protocol.collector), not the interpreter's, Textual's and the codecs'
        self.call_after_refresh(freeze_heap)

    def on_unmount(self) -> None:
        sys.setswitchinterval(self._switch_interval)

    def update_panels(self) -> None:
        """One screen update from one snapshot."""
        start = time.monotonic()
        s = self.listener.snapshot()
        try:
            self._draw(s)
        except NoMatches:
            return              # a last timer tick while the app closes its screen
        self.refresh_log.append((start, s.state, s.fault))
        error = self.listener.error
        if error is not None and not self._error_shown:
            self._error_shown = True
            self.notify(f"bus reader stopped: {error}", severity="error", timeout=60)

    def _draw(self, s: Snapshot) -> None:
        # every panel has a fixed size (CSS): an update repaints, it never re-lays out;
        # a panel repaints only its changed lines (a repaint is most of the cost)
        live = self.port is not None
        self._put("controller", render.controller_panel(s))
        self._put("commands", render.command_panel(s, live, self.source))
        self._put("streams", render.streams_table(s))
        self._put("drives", render.drives_table(s))
        width = self._panel("plots").content_size.width or _PLOT_WIDTH
        plots = [(name, unit, take(s)) for name, unit, take in PLOTS]
        self._put("plots", render.plots_panel(plots, width))
        self._put("estimator", render.estimator_panel(s))
        self._put("history", render.history_panel(s))

    def _panel(self, wid: str) -> TextPanel:
        panel = self._panels.get(wid)
        if panel is None or not panel.is_attached:
            panel = self._panels[wid] = self.query_one(f"#{wid}", TextPanel)
        return panel

    def _put(self, wid: str, content: Text) -> None:
        self._panel(wid).show(content)

    def _hook_estop(self) -> None:
        driver = self._driver
        if driver is None or self.port is None:
            return
        forward = driver.send_message

        def send_message(message) -> None:
            if isinstance(message, events.Key) and message.key in ESTOP_KEYS:
                if not self._estop_now():
                    self.post_message(EstopFailed())     # thread-safe, never waits
                return
            forward(message)

        driver.send_message = send_message

    def _estop_now(self) -> bool:
        try:
            self.port.send("estop")
        except (can.CanError, OSError):
            return False
        self.sent.append(("estop", time.monotonic()))
        return True

    def on_estop_failed(self, message: EstopFailed) -> None:
        self.notify("E-stop NOT sent: bus error", severity="error")

    def action_command(self, command: str) -> None:
        if self.port is None:
            self.notify("trace replay: no bus to send on", severity="warning")
            return
        try:
            self.port.send(command)
        except (can.CanError, OSError) as exc:
            self.notify(f"{command} not sent: {exc}", severity="error")
            return
        self.sent.append((command, time.monotonic()))
