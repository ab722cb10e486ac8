"""Decoded values reach the handler of their type, or of their nearest registered base."""

from __future__ import annotations

import doctest

import can_protocol.dispatch
from can_protocol import Dispatcher, ImuGyro


def test_exact_type_subclass_and_unknown_type() -> None:
    seen: list[tuple[str, object, float]] = []

    class Gyro2(ImuGyro):
        pass

    route = Dispatcher({ImuGyro: lambda v, now: seen.append(("gyro", v, now))})
    gyro = ImuGyro(*([0] * len(ImuGyro._fields)))
    route(gyro, 1.0)
    route(Gyro2(*gyro), 2.0)
    route("not a frame", 3.0)
    route("not a frame", 4.0)  # remembered as unhandled
    assert [(k, t) for k, _, t in seen] == [("gyro", 1.0), ("gyro", 2.0)]
    fast = Dispatcher({ImuGyro: lambda v, now: seen.append(("fast", v, now))}).route
    fast(Gyro2(*gyro), 5.0)
    fast("not a frame", 6.0)
    fast(gyro, 7.0)
    assert [(k, t) for k, _, t in seen[2:]] == [("fast", 5.0), ("fast", 7.0)]


def test_module_doctest() -> None:
    assert doctest.testmod(can_protocol.dispatch).failed == 0
