"""Foxglove channels of the bus: one conversion for the MCAP exporter and the live bridge.

:mod:`~firmware_py.foxglove.topics` names the topics; :mod:`~firmware_py.foxglove.schema`
makes JSON schemas from the DBC; :mod:`~firmware_py.foxglove.convert` turns one frame into
the messages of every channel it feeds (pure: frames in, messages out);
:mod:`~firmware_py.foxglove.scene` builds the 3D transforms and primitives;
:mod:`~firmware_py.foxglove.sink` hands the messages to foxglove-sdk channels (an MCAP file
or a WebSocket server); :mod:`~firmware_py.foxglove.bridge` is ``firmware-py bridge``.
See docs/foxglove.md.
"""
