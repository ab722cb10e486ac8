"""filterpy's ``ExtendedKalmanFilter``, imported without ``scipy.stats`` until it is used.

Every filter module of ``filterpy.kalman`` runs ``from filterpy.stats import logpdf`` for
its ``log_likelihood`` property, and ``filterpy.stats`` imports ``scipy.stats`` at once:
0.4 s of a controller's 1.9 s import on the host, about 40 % of it (35 s) in the SocketCAN
guest under software emulation (docs/tests.md). The shell's estimator never reads the
likelihood. So, unless something imported it already, ``filterpy.stats`` is put in
``sys.modules`` as a stand-in package that loads the real one (``filterpy/stats/stats.py``,
and with it ``scipy.stats``) the first time any of its names is used: ``logpdf`` is a
function that does so when called, every other name on first access. The real
``filterpy.stats`` is filterpy's own code, unchanged; only when it runs moves.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import types
from typing import Any

__all__ = ["ExtendedKalmanFilter"]

_NAME = "filterpy.stats"


class _DeferredStats(types.ModuleType):
    """``filterpy.stats`` until one of its names is used (module docstring)."""

    def __init__(self, path: list[str]) -> None:
        super().__init__(_NAME, "filterpy.stats, loaded on first use")
        self.__path__ = path           # a package: filterpy.stats.stats still imports
        self.__package__ = _NAME

    @staticmethod
    def logpdf(*args: Any, **kwargs: Any) -> Any:
        return _real().logpdf(*args, **kwargs)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(_real(), name)

    def __dir__(self) -> list[str]:
        return dir(_real())


def _real() -> types.ModuleType:
    return importlib.import_module(_NAME + ".stats")


def _install() -> None:
    if _NAME in sys.modules:
        return
    # found, not imported: filterpy's __init__ imports all of filterpy, stats included
    spec = importlib.util.find_spec("filterpy")
    if spec is None or not spec.submodule_search_locations:
        return                          # not the package we know: import it as it is
    stats = os.path.join(spec.submodule_search_locations[0], "stats")
    if not os.path.isfile(os.path.join(stats, "stats.py")):
        return
    sys.modules[_NAME] = _DeferredStats([stats])


_install()

from filterpy.kalman import ExtendedKalmanFilter  # noqa: E402 - after the stand-in
