"""Effects the true robot has and the paper's model leaves out.

A disturbance acceleration (constant plus sinusoids), a constant external torque on
the shell (hoop) and a smooth rolling resistance. They are packed into two float64
arrays for the compiled plant kernels:

* ``ext = [d_const(n), tau_ext(n), b, c, eps]`` with ``n`` = 3 (ball) or 1 (hoop);
* ``dist`` rows ``[axis, amp, freq, phase]``: ``d_acc[axis] += amp cos(freq t + phase)``.

``d_acc`` is **added** to ``omega'`` (ball) or ``phi''`` (hoop). The paper adds its
``d`` to ``e_w' = omega_d' - omega'``, so the paper's disturbance is ``d_acc = -d``.
The rolling-resistance torque on the shell is ``-b w - c w / sqrt(|w|^2 + eps^2)``, a
viscous part plus a Coulomb part smoothed below the speed ``eps``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from firmware_py.config.typed import require

__all__ = ["PlantEffects", "effects_vectors", "disturbance_at"]


@dataclass(frozen=True)
class PlantEffects:
    """Unmodelled effects of the plant (see module docstring for the formulas).

    disturbance : constant ``d_acc`` [rad/s^2], 3 values (ball) or 1 (hoop), () = 0.
    dist_axis, dist_amp, dist_freq, dist_phase : one entry per sinusoid
    (axis index, amplitude [rad/s^2], angular frequency [rad/s], phase [rad]).
    external_torque : constant torque on the shell / hoop [N m], () = 0.
    rolling_viscous : b [N m s/rad]; rolling_coulomb : c [N m];
    coulomb_speed : eps [rad/s] (> 0).
    friction_mu : Coulomb friction coefficient at the contact (ball only): the shell slips
    when the contact force the motion needs exceeds ``mu N`` (``hil_bench.plant.slip``);
    None = rolls whatever the force (no slip). creep : creep coefficient [1/N], the
    creepage per newton of tangential force below the limit (0 = none; needs
    ``friction_mu``).
    """

    disturbance: tuple[float, ...] = ()
    dist_axis: tuple[int, ...] = ()
    dist_amp: tuple[float, ...] = ()
    dist_freq: tuple[float, ...] = ()
    dist_phase: tuple[float, ...] = ()
    external_torque: tuple[float, ...] = ()
    rolling_viscous: float = 0.0
    rolling_coulomb: float = 0.0
    coulomb_speed: float = 0.01
    friction_mu: float | None = None
    creep: float = 0.0

    def __post_init__(self) -> None:
        k = len(self.dist_amp)
        for name in ("dist_axis", "dist_freq", "dist_phase"):
            n = len(getattr(self, name))
            require(n == k, name, f"needs one entry per dist_amp entry ({k}), got {n}")
        require(all(a >= 0 for a in self.dist_axis), "dist_axis", "axis indices must be >= 0")
        require(self.rolling_viscous >= 0.0, "rolling_viscous", "must be >= 0")
        require(self.rolling_coulomb >= 0.0, "rolling_coulomb", "must be >= 0")
        require(self.coulomb_speed > 0.0, "coulomb_speed", "must be > 0")
        require(self.friction_mu is None or self.friction_mu > 0.0, "friction_mu",
                f"must be > 0 (or absent: no slip), got {self.friction_mu!r}")
        require(self.creep >= 0.0, "creep", f"must be >= 0, got {self.creep!r}")
        require(self.creep == 0.0 or self.friction_mu is not None, "creep",
                "needs friction_mu (creep is the contact's behaviour below the limit)")


def effects_vectors(effects: PlantEffects, n_axes: int) -> tuple[np.ndarray, np.ndarray]:
    """Pack ``effects`` for a plant with ``n_axes`` rotational axes (ball 3, hoop 1).

    Returns ``(ext, dist)``: ext float64[2 n_axes + 3], dist float64[K, 4] (K >= 1;
    one zero row when there is no sinusoid).
    """
    for name in ("disturbance", "external_torque"):
        n = len(getattr(effects, name))
        require(n in (0, n_axes), name, f"needs {n_axes} values (or none), got {n}")
    require(
        all(a < n_axes for a in effects.dist_axis),
        "dist_axis",
        f"axis indices must be < {n_axes}, got {effects.dist_axis}",
    )
    ext = np.zeros(2 * n_axes + 3)
    if effects.disturbance:
        ext[:n_axes] = effects.disturbance
    if effects.external_torque:
        ext[n_axes : 2 * n_axes] = effects.external_torque
    ext[2 * n_axes] = effects.rolling_viscous
    ext[2 * n_axes + 1] = effects.rolling_coulomb
    ext[2 * n_axes + 2] = effects.coulomb_speed
    k = len(effects.dist_amp)
    dist = np.zeros((max(k, 1), 4))
    for i in range(k):
        dist[i] = (effects.dist_axis[i], effects.dist_amp[i], effects.dist_freq[i],
                   effects.dist_phase[i])
    return ext, dist


@njit(cache=True, error_model="numpy")
def disturbance_at(t: float, ext: np.ndarray, dist: np.ndarray, n_axes: int, out: np.ndarray
                   ) -> None:
    """Write ``d_acc(t)`` (n_axes,) into ``out``."""
    for i in range(n_axes):
        out[i] = ext[i]
    for k in range(dist.shape[0]):
        amp = dist[k, 1]
        if amp != 0.0:
            out[int(dist[k, 0])] += amp * np.cos(dist[k, 2] * t + dist[k, 3])
