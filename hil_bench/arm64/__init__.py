"""An aarch64 (arm64) Debian root under qemu-user, for cross-architecture checks.

The robot's computer is likely arm64; :func:`ensure_root` builds (once, cached) a Debian
arm64 root with this project's dependencies at the host's versions, and
:func:`run_in_root` runs a command of this checkout in it. ``hil-bench arm64 replay``
replays a trace recorded here into a controller built there (docs/traces.md).
"""

from hil_bench.arm64.root import Arm64Error, Arm64Root, cache_root, ensure_root, run_in_root

__all__ = ["Arm64Error", "Arm64Root", "cache_root", "ensure_root", "run_in_root"]
