"""Runs as Foxglove sees them: MCAP export of a trace and the shipped layout.

See docs/foxglove.md; the conversion itself is :mod:`firmware_py.foxglove` (shared with
the live bridge).
"""
