"""Two emulated CubeMars AK actuators in MIT mode around the same plant as the native
emulator (docs/drives.md): :class:`~hil_bench.emulator.cubemars.core.CubeMarsEmulatorCore`."""
