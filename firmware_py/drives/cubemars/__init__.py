"""The CubeMars AK drive family (MIT mode): ``family`` (the controller side) and ``panel``
(the console's drive panel); the emulated drives are ``hil_bench/emulator/cubemars/`` and
the frames ``can_protocol/cubemars.py`` (docs/drives.md)."""
