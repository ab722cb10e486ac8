"""What of the bench's numerics depends on the machine: digests to compare across CPUs.

Prints one JSON line per piece, each with a digest of the exact bits (sha256 of the
float64 bytes, 16 hex digits), so two machines (or one machine under two settings)
are compared with ``diff`` on the outputs:

* ``libm_<f>``: Python's ``math.<f>`` (the C library's libm, which numba's kernels call
  too) on 300 000 fixed arguments, with ``differs_from`` when ``--against`` is given;
* ``blas_dot``: ``numpy.dot`` of two fixed 1000-vectors (OpenBLAS picks its kernels by
  CPU; scipy's DOP853 error norm goes through it);
* ``rolling_reference``: the table of the paper laws' rolling reference
  (``firmware_py.control.reference.RollingReference``, scipy ``solve_ivp`` DOP853);
* ``study_spinning`` (with ``--study``): the ball study's bounded non-adaptive case
  (thin shell, ``J_pc = 0.04``): how the run ends, and the digest of its trajectory up to
  1, 3, 5 and 10 s (a chaotic run: where the digests part shows when the bits did).

``--save FILE.npz`` keeps the raw arrays; ``--against FILE.npz`` counts the elements
that differ from a saved run (another machine's).

Run: ``python benchmarks/machine_bits.py [--study] [--save a.npz] [--against b.npz]``;
in the aarch64 root: ``hil-bench arm64 run --out DIR -- python benchmarks/machine_bits.py
--save /out/arm64.npz``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import platform
import random

import numpy as np

LIBM = {
    "sin": lambda x: math.sin(x), "cos": lambda x: math.cos(x),
    "exp": lambda x: math.exp(x / 3.0), "log": lambda x: math.log(abs(x) + 1e-3),
    "pow": lambda x: math.pow(abs(x), 1.37), "atan2": lambda x: math.atan2(x, 1.3),
    "acos": lambda x: math.acos(x / 50.0), "tan": lambda x: math.tan(x),
}


def _digest(a: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(a, dtype=np.float64).tobytes()).hexdigest()[:16]


def pieces(study: bool) -> dict[str, np.ndarray]:
    """The arrays whose bits are compared (module docstring)."""
    rng = random.Random(1)
    xs = [rng.uniform(-50.0, 50.0) for _ in range(300_000)]
    out = {f"libm_{name}": np.array([f(x) for x in xs]) for name, f in LIBM.items()}
    v = np.random.default_rng(2).standard_normal((2, 1000))
    out["blas_dot"] = np.array([np.dot(v[0], v[1])])
    from firmware_py.control.reference import RollingReference
    ref = RollingReference(0.2, duration_s=20.0)
    out["rolling_reference"] = np.concatenate([ref.kx.ravel(), ref.kdx.ravel()])
    if study:
        from hil_bench.studies.ball_paper import Case, run_case
        res = run_case(Case(adaptive=False, jpc=0.04))
        out["study_t"] = res.t
        out["study_meas"] = res.meas
        out["study_end"] = np.array([res.duration_s, float(res.completed)])
        out["study_reason"] = np.frombuffer(res.reason.encode().ljust(96)[:96], dtype=np.uint8)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--study", action="store_true", help="also the chaotic study case")
    parser.add_argument("--save", help="write the arrays to this .npz")
    parser.add_argument("--against", help="count differing elements against this .npz")
    args = parser.parse_args(argv)
    data = pieces(args.study)
    other = dict(np.load(args.against)) if args.against else {}
    machine = platform.machine()
    for name, arr in data.items():
        if name.startswith("study_"):
            continue
        line = {"name": name, "machine": machine, "n": int(arr.size), "digest": _digest(arr)}
        if name in other and other[name].shape == arr.shape:
            line["differs_from"] = int(np.count_nonzero(other[name] != arr))
        print(json.dumps(line), flush=True)
    if args.study:
        t, meas = data["study_t"], data["study_meas"]
        line = {"name": "study_spinning", "machine": machine,
                "t_end_s": round(float(data["study_end"][0]), 4),
                "completed": bool(data["study_end"][1]),
                "reason": bytes(data["study_reason"]).decode().strip(),
                "digest_to": {f"{tc:g}s": _digest(meas[t <= tc]) for tc in (1.0, 3.0, 5.0, 10.0)}}
        if "study_t" in other:
            n = min(len(t), len(other["study_t"]))
            diff = np.any(other["study_meas"][:n] != meas[:n], axis=1)
            line["first_difference_s"] = float(t[:n][np.argmax(diff)]) if diff.any() else None
        print(json.dumps(line), flush=True)
    if args.save:
        np.savez(args.save, **data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
