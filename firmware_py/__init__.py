"""The controller of the sphere robot.

Importing the package points numba's kernel cache at a directory keyed on the kernels'
sources (:mod:`firmware_py.kernel_cache`): it must happen before any kernel is decorated.
"""

from firmware_py.kernel_cache import configure_default as _configure_kernel_cache

_configure_kernel_cache()
