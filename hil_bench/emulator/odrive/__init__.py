"""An emulated pair of ODrive axes on CANSimple around the same plant as the native
emulator (docs/drives.md): :class:`~hil_bench.emulator.odrive.core.ODriveEmulatorCore`."""
