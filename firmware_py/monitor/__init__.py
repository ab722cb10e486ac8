"""``firmware-py monitor``: an operator's console on the bus.

:mod:`.model` is the pure state of the bus (streams, controller, drives, plots), fed one
frame at a time; :mod:`.drives` the per-family drive adapters; :mod:`.listener` the
python-can listener that feeds the model from the bus reader's thread (and a recorded
trace at its own speed); :mod:`.app` the Textual dashboard on top. Only :mod:`.app`
imports Textual.
"""

from firmware_py.monitor.model import BusModel, Snapshot

__all__ = ["BusModel", "Snapshot"]
