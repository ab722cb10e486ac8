"""The native family's emulated drives: motor controllers on the sphere contract."""
