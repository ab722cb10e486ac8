"""Two emulated moteus servos on CAN FD around the same plant as the native emulator
(docs/drives.md): :class:`~hil_bench.emulator.moteus.core.MoteusEmulatorCore`."""
