"""Route decoded frame values to their handlers by type.

Both ends of the bus decode a frame into a typed value (``ImuGyro``, ``TorqueCmd``, ...)
and hand it to the handler registered for that type. A :class:`Dispatcher` does that with
one dictionary look-up per frame; a value whose exact type has no entry is routed to the
handler of its nearest registered base class (as an ``isinstance`` chain would), or
dropped when there is none, and that answer is remembered.

>>> seen = []
>>> route = Dispatcher({int: lambda value, now: seen.append((value, now))}).route
>>> route(3, 0.5); route(True, 1.0); route("ignored", 2.0)
>>> seen
[(3, 0.5), (True, 1.0)]
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["Dispatcher", "Handler"]

Handler = Callable[[Any, float], None]


class Dispatcher:
    """Call ``handlers[type(value)](value, now)`` for each decoded value.

    ``route`` is the call itself as a bound method: the hot paths hold that, which CPython
    calls more cheaply than an instance with ``__call__``.
    """

    __slots__ = ("_handlers",)

    def __init__(self, handlers: Mapping[type, Handler]) -> None:
        self._handlers: dict[type, Handler | None] = dict(handlers)

    def route(self, value: Any, now: float) -> None:
        """Hand ``value`` to its handler (none: dropped)."""
        try:
            take = self._handlers[type(value)]
        except KeyError:
            take = self._resolve(type(value))
        if take is not None:
            take(value, now)

    __call__ = route

    def handler_for(self, kind: type) -> Handler | None:
        """The handler :meth:`route` calls for a value of type ``kind`` (None: dropped)."""
        try:
            return self._handlers[kind]
        except KeyError:
            return self._resolve(kind)

    def _resolve(self, kind: type) -> Handler | None:
        take = next((f for base, f in self._handlers.items()
                     if f is not None and issubclass(kind, base)), None)
        self._handlers[kind] = take
        return take
