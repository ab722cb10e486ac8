"""Re-acquiring the body rate after a run of gated gyro frames (docs/estimation.md,
"Robustness").

Why: the motion model (angular acceleration a random walk of density
``angular_jerk_psd``) cannot follow a step of the angular acceleration, which is what
slip at the contact makes (the rolling constraint lets go, the pendulum torque spins the
shell). The accelerometer, whose model assumes rolling, is then rightly gated; but the
gyro is gated too, against the filter's own over-confident prediction, and once it is,
nothing corrects the rate: every later frame is further off (a lock-out), and
``gate_fault_count`` of them latch ``estimator_gating`` although the sensor is fine.
After ``gyro_reacquire_after`` consecutive gated gyro frames the rate and angular
acceleration covariances are opened by a bounded amount
(``P_ww += sigma_w^2 I``, ``P_aa += sigma_a^2 I``, ``reacquire_omega_std``,
``reacquire_alpha_std``) and the frame's gyro update is tried again with the same
gate. A gyro off by more than about ``sqrt(gate) sigma_w`` (2.3 rad/s with the
defaults) still fails it, and the run goes on to the fault.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from firmware_py.estimation.kernels import gyro_model, update3

__all__ = ["gyro_reacquire_kernel"]


@njit(cache=True)
def gyro_reacquire_kernel(xn, P, gyro_b, rg, gate, omega_var, alpha_var, H, S, d2):
    """Open the rate and angular-acceleration blocks of ``P`` by ``omega_var``,
    ``alpha_var`` and retry the gyro update (body-frame reading ``gyro_b``, noise
    variance ``rg``). ``d2[0]`` receives the retry's squared Mahalanobis distance;
    returns True if it is within ``gate`` (the state and ``P`` updated)."""
    for i in range(3):
        P[3 + i, 3 + i] += omega_var
        P[6 + i, 6 + i] += alpha_var
    h = np.empty(3)
    y = np.empty(3)
    gyro_model(xn, h, H)
    for i in range(3):
        y[i] = gyro_b[i] - h[i]
    d2[0] = update3(xn, P, y, H, rg, gate, S)
    return d2[0] <= gate
