"""The state history of the position-fix fusion as a ring of arrays.

Per control period (an entry): its time and step, the posterior at its end (nominal
state, ``P``, the radius-scale block ``[s, sigma_s^2, c (17)]``), the IMU frames fused in
it (``[gyro (3), accel (3), mag (3), has_mag, reacquired]``, sensor frame; the last
flag: the frame's gyro was re-acquired, ``reacquire``) and the fixes applied at
it (``[z_x, z_y, r_var, dt_c]``, controller frame). Why arrays: the compiled replay
(``fix_replay.replay_kernel``) reads and rewrites them in place, with no Python object
per period. Entry ``k`` (0 the oldest, ``n - 1`` the live period, whose posterior is the
filter's own state until the next period saves it) lives in slot ``(head + k) % depth``.
"""

from __future__ import annotations

import numpy as np

from firmware_py.estimation.kernels import N_ERR, N_NOM

__all__ = ["History"]


class History:
    """At most ``depth`` entries; the oldest is dropped when a period is added to a full
    ring. The per-entry IMU and fix capacities grow (doubling) when a period needs more."""

    def __init__(self, depth: int) -> None:
        self.depth = int(depth)
        d = self.depth
        self.t = np.zeros(d)
        self.dt = np.zeros(d)
        self.nom = np.zeros((d, N_NOM))
        self.P = np.zeros((d, N_ERR, N_ERR))
        self.aug = np.zeros((d, 2 + N_ERR))
        self.n_imu = np.zeros(d, dtype=np.int64)
        self.imu = np.zeros((d, 1, 11))
        self.n_fix = np.zeros(d, dtype=np.int64)
        self.fix = np.zeros((d, 1, 4))
        self.head = 0
        self.n = 0

    def clear(self, t: float) -> None:
        """Only the live entry, at time ``t``."""
        self.head = 0
        self.n = 0
        self.push(t, 0.0)

    def slot(self, k: int) -> int:
        """The slot of entry ``k`` (0 the oldest)."""
        return (self.head + k) % self.depth

    def push(self, t: float, dt: float) -> int:
        """Append a period (dropping the oldest if full); returns its slot."""
        if self.n >= self.depth:
            self.head = (self.head + 1) % self.depth
            self.n -= 1
        s = (self.head + self.n) % self.depth
        self.n += 1
        self.t[s] = t
        self.dt[s] = dt
        self.n_imu[s] = 0
        self.n_fix[s] = 0
        return s

    def add_imu(self, gyro: np.ndarray, accel: np.ndarray, mag: np.ndarray | None,
                reacquired: bool = False) -> None:
        """Record an IMU frame fused in the live period."""
        s = self.slot(self.n - 1)
        i = int(self.n_imu[s])
        if i == self.imu.shape[1]:
            self.imu = _grown(self.imu)
        row = self.imu[s, i]
        row[0:3] = gyro
        row[3:6] = accel
        if mag is None:
            row[6:10] = 0.0
        else:
            row[6:9] = mag
            row[9] = 1.0
        row[10] = 1.0 if reacquired else 0.0
        self.n_imu[s] = i + 1

    def add_fix(self, k: int, z: np.ndarray, r_var: float, dtc: float) -> int:
        """Record a fix applied at entry ``k``; returns its index in that entry."""
        s = self.slot(k)
        i = int(self.n_fix[s])
        if i == self.fix.shape[1]:
            self.fix = _grown(self.fix)
        self.fix[s, i, 0:2] = z
        self.fix[s, i, 2] = r_var
        self.fix[s, i, 3] = dtc
        self.n_fix[s] = i + 1
        return i

    def entry_at(self, tc: float) -> int | None:
        """Index of the last entry at or before ``tc`` (None: older than all)."""
        t = self.t
        for k in range(self.n - 1, -1, -1):
            if t[(self.head + k) % self.depth] <= tc + 1e-9:
                return k
        return None

    def inflate_position(self, add: float) -> None:
        """Add ``add`` to the position variances of every stored posterior (the live
        entry's slot too: it is overwritten when its period is saved)."""
        self.P[:, 15, 15] += add
        self.P[:, 16, 16] += add


def _grown(a: np.ndarray) -> np.ndarray:
    out = np.zeros((a.shape[0], 2 * a.shape[1], a.shape[2]))
    out[:, : a.shape[1]] = a
    return out
