"""The law's measured state from the EKF's nominal state, in one compiled call.

``out`` (12,) <- ``[x (5,), omega_world (3,), q (2,), dq (2,)]``: the contact point
``n[16:18]``, the attitude chart ``(u_o, v_o, psi)`` of eq. (1) from the rotation matrix
``R(n[0:4])`` (:func:`~firmware_py.model.rotations.quat_to_matrix`,
:func:`~firmware_py.model.kinematics.matrix_to_chart`), the world angular velocity
``omega = R omega_body`` and the pendulum angles and rates passed through.

The same operations as the snapshot (``ShellEstimator.estimate``) in one call instead of
two kernel calls, a matrix product and five slice assignments from Python; the product
is numba's ``@`` (BLAS gemv, as numpy's), which gives numpy's bits here:
``benchmarks/frame_digest.py`` compares the frames against the older form.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from firmware_py.model.kinematics import matrix_to_chart
from firmware_py.model.rotations import quat_to_matrix

__all__ = ["measured_state_kernel"]


@njit(cache=True, error_model="numpy")
def measured_state_kernel(nominal: np.ndarray, q: np.ndarray, dq: np.ndarray,
                          out: np.ndarray) -> None:
    """``out`` (12,) <- ``[n[16:18], chart(R(n[0:4])), R(n[0:4]) n[4:7], q, dq]``."""
    Rm = quat_to_matrix(nominal[0:4])
    out[0] = nominal[16]
    out[1] = nominal[17]
    out[2:5] = matrix_to_chart(Rm)
    out[5:8] = Rm @ np.ascontiguousarray(nominal[4:7])
    out[8] = q[0]
    out[9] = q[1]
    out[10] = dq[0]
    out[11] = dq[1]
