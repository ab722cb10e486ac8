"""Position fixes from the bus into the estimator, once per period.

The intake buffers each valid ``PositionFix`` with its capture time on the core's clock
(receive time minus the age the frame reports); :func:`take_fixes` hands them to the
estimator with their age at this period, logs the transitions of the ``degraded`` flag
and clears the buffer. Without ``[localizer]`` the estimator has no ``update_fix`` and
fixes are dropped (a warning, once per process).
"""

from __future__ import annotations

import logging

log = logging.getLogger("firmware_py.runtime.core")

__all__ = ["take_fixes"]

_warned = False   # the warning of fixes without [localizer], once per process


def take_fixes(estimator, fixes: list[tuple[float, float, float, float]], now: float) -> None:
    """Fuse ``fixes`` ``(x, y, std, t_capture)`` into ``estimator`` at time ``now`` [s]."""
    global _warned
    update = getattr(estimator, "update_fix", None)
    if update is None:
        if not _warned:
            log.warning("position fixes received, no [localizer] configured: ignored")
            _warned = True
        fixes.clear()
        return
    before = estimator.degraded
    for x, y, std, t_capture in fixes:
        update(x, y, std, now - t_capture)
    fixes.clear()
    if estimator.degraded != before:
        log.info("position estimate %s", "recovered: fixes accepted again" if before
                 else "degraded")
