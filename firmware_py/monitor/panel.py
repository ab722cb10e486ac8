"""A text panel that repaints only the lines whose text changed.

A Textual ``Static`` re-renders its whole content on every ``update`` (the text is
converted, wrapped and cut into lines again) and the compositor repaints all its lines.
:class:`TextPanel` keeps one rendered line (a ``Strip``) per line of its text:
:meth:`TextPanel.show` compares each line (text and styles) with the one on the screen,
renders only the changed ones and marks only their rows dirty (``Widget.refresh`` with
a region), so Textual's style cache and the terminal driver redo just those rows. Lines
are not wrapped: a line wider than the panel is cut at its edge.
"""

from __future__ import annotations

from rich.text import Text
from textual.geometry import Region
from textual.strip import Strip
from textual.widgets import Static

__all__ = ["TextPanel"]


class TextPanel(Static):
    """A fixed-size panel of unwrapped text lines (Textual's line API)."""

    def __init__(self, *, id: str | None = None) -> None:  # noqa: A002 - Textual's name
        super().__init__(id=id)
        self._text = Text()
        self._keys: list[tuple] = []
        self._strips: list[Strip] = []
        self._width = -1

    @property
    def content(self) -> Text:
        """The text shown (the last one given to :meth:`show`)."""
        return self._text

    def show(self, text: Text) -> int:
        """Show ``text``; returns how many lines were repainted."""
        self._text = text
        lines = text.split("\n", allow_blank=True)
        width = self.content_size.width
        if width != self._width:            # a new size: every line again
            self._width = width
            self._keys, self._strips = [], []
        console = self.app.console
        n_old = len(self._keys)
        changed = []
        for y, line in enumerate(lines):
            key = (line.plain, tuple(line.spans), line.style)
            if y < n_old and self._keys[y] == key:
                continue
            strip = Strip(list(line.render(console, end="")))
            if y < n_old:
                self._keys[y], self._strips[y] = key, strip
            else:
                self._keys.append(key)
                self._strips.append(strip)
            changed.append(y)
        if len(lines) < n_old:               # lines gone: blank rows
            changed.extend(range(len(lines), n_old))
            del self._keys[len(lines):], self._strips[len(lines):]
        for y in changed:
            self.refresh(Region(0, y, max(width, 1), 1))
        return len(changed)

    def render_line(self, y: int) -> Strip:
        if y < len(self._strips):
            return self._strips[y]
        return Strip.blank(self.content_size.width)
