"""The plots panel and the line-repainting text panel."""

from __future__ import annotations

import asyncio
from statistics import fmean

import numpy as np
import pytest
from rich.console import Console
from rich.text import Text
from textual.app import App, ComposeResult
from textual.renderables.sparkline import Sparkline

from firmware_py.monitor import render
from firmware_py.monitor.panel import TextPanel


def _textual_bars(data: list[float], width: int) -> str:
    console = Console(width=width, file=open("/dev/null", "w"))  # noqa: SIM115
    options = console.options.update_width(width)
    segments = Sparkline(data, width=width, summary_function=fmean).__rich_console__(
        console, options)
    return "".join(s.text for s in segments)


@pytest.mark.parametrize("n, width", [(2000, 156), (157, 156), (156, 156), (9, 4)])
def test_sparkline_has_the_columns_of_textual_sparkline(n: int, width: int) -> None:
    # small integers: every bucket sum is exact, so both means are the same number
    data = [float(v) for v in np.random.default_rng(n).integers(-50, 50, n)]
    assert render.sparkline(data, width) == _textual_bars(data, width)


def test_sparkline_stretches_fewer_samples_than_columns() -> None:
    # column k shows sample k n // width (Textual's Sparkline steps by an accumulated
    # float there, which can land one column off at a boundary)
    data = [float(v) for v in np.random.default_rng(1).integers(-50, 50, 30)]
    bars = render.sparkline(data, 156)
    each = [render.sparkline([min(data), v, max(data)], 3)[1] for v in data]
    assert bars == "".join(each[k * 30 // 156] for k in range(156))


def test_sparkline_edges() -> None:
    assert render.sparkline([], 4) == "▁▁▁▁"
    assert render.sparkline([1.0, 1.0, 1.0], 3) == "▁▁▁"            # no range: the floor
    assert render.sparkline([0.0, float("nan"), 1.0], 3) == "▁▁█"    # NaN shown at the floor
    assert render.sparkline([float("nan")] * 3, 3) == "???"


def test_plots_panel_two_lines_per_plot_of_the_width() -> None:
    text = render.plots_panel([("a", "N m", (0.0, 1.0, -1.0)), ("b", "rad", ())], 10)
    lines = text.plain.split("\n")
    assert lines[0] == "a: -1.000 N m  [-1.000 .. +1.000]"
    assert len(lines[1]) == 10 and lines[2] == "b: -" and lines[3] == "▁" * 10


class _One(App):
    def compose(self) -> ComposeResult:
        yield TextPanel(id="p")


def test_text_panel_repaints_only_changed_lines() -> None:
    async def go() -> list[int]:
        app = _One()
        async with app.run_test(size=(40, 10)) as pilot:
            panel = app.query_one(TextPanel)
            counts = [panel.show(Text("one\ntwo\nthree"))]
            await pilot.pause()
            counts.append(panel.show(Text("one\nTWO\nthree")))
            counts.append(panel.show(Text("one\nTWO\nthree")))
            t = Text("one\nTWO\n")
            t.append("three", "bold")                  # a style change is a change
            counts.append(panel.show(t))
            counts.append(panel.show(Text("one")))     # two lines gone: two rows blanked
            await pilot.pause()
            assert panel.content.plain == "one"
            assert panel.render_line(0).text == "one"
            assert panel.render_line(1).text.strip() == ""
        return counts

    assert asyncio.run(go()) == [3, 1, 0, 1, 2]
