"""filterpy's ``ExtendedKalmanFilter``, imported without what the shell never uses.

``import filterpy`` imports every subpackage of filterpy, and two of them pull in large
parts of scipy the estimator does not need:

* ``filterpy.stats`` imports ``scipy.stats`` (0.4 s of a controller's 1.9 s import on the
  host, about 40 % of it, 35 s, in the SocketCAN guest under software emulation:
  docs/tests.md); every filter module of ``filterpy.kalman`` runs
  ``from filterpy.stats import logpdf`` for its ``log_likelihood`` property, which the
  shell's estimator never reads;
* ``filterpy.discrete_bayes`` imports ``scipy.ndimage`` (0.1 s on the host), for the
  histogram filter, which nothing here uses.

So, unless something imported them already, each is put in ``sys.modules`` as a stand-in
package that loads the real one (``filterpy/stats/stats.py``,
``filterpy/discrete_bayes/discrete_bayes.py``, and with them scipy's modules) the first
time any of its names is used: ``filterpy.stats.logpdf`` is a function that does so when
called, every other name on first access. The real modules are filterpy's own code,
unchanged; only when they run moves.
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import sys
import types
from typing import Any

__all__ = ["ExtendedKalmanFilter"]

#: the deferred subpackages -> the module their ``__init__`` star-imports
DEFERRED = {"filterpy.stats": "filterpy.stats.stats",
            "filterpy.discrete_bayes": "filterpy.discrete_bayes.discrete_bayes"}


class _Deferred(types.ModuleType):
    """A filterpy subpackage until one of its names is used (module docstring)."""

    def __init__(self, name: str, path: list[str]) -> None:
        super().__init__(name, f"{name}, loaded on first use")
        self.__path__ = path           # a package: its submodule still imports
        self.__package__ = name

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(_real(self.__name__), name)

    def __dir__(self) -> list[str]:
        return dir(_real(self.__name__))


class _DeferredStats(_Deferred):
    """``filterpy.stats``, whose ``logpdf`` the filter modules bind when imported."""

    @staticmethod
    def logpdf(*args: Any, **kwargs: Any) -> Any:
        return _real("filterpy.stats").logpdf(*args, **kwargs)


def _real(package: str) -> types.ModuleType:
    return importlib.import_module(DEFERRED[package])


def _install() -> None:
    # found, not imported: filterpy's __init__ imports all of filterpy
    spec = importlib.util.find_spec("filterpy")
    if spec is None or not spec.submodule_search_locations:
        return                          # not the package we know: import it as it is
    root = spec.submodule_search_locations[0]
    for package, real in DEFERRED.items():
        path = os.path.join(root, package.split(".")[1])
        if package in sys.modules or not os.path.isfile(
                os.path.join(path, real.rsplit(".", 1)[1] + ".py")):
            continue
        kind = _DeferredStats if package == "filterpy.stats" else _Deferred
        sys.modules[package] = kind(package, [path])


_install()

from filterpy.kalman import ExtendedKalmanFilter  # noqa: E402 - after the stand-ins
