"""The robot's pose, not on the bus: the controller's estimate and the emulator's truth.

The bus carries sensor readings and commands, not the estimate; the estimate comes from
the controller itself (a replay of the trace into the core, or the demo's sampled run),
the true state from the emulator (the demo only). :class:`RobotStates` turns one sample
of them into the ``world -> shell`` (and ``shell_true -> pendulum_true``) transforms,
the JSON state and tracking channels, and, at a lower rate, the reference and driven
paths as lines. Layouts: the estimate ``(x(5), omega(3), q(2), dq(2))`` of
``ControllerCore.meas``; the true state ``[u_b, v_b, qw, qx, qy, qz, w(3), q1, q2, dq1,
dq2]``; the reference's first two entries are the reference position.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence

import numpy as np

from firmware_py.foxglove import topics as tp
from firmware_py.foxglove.convert import Out, ns
from firmware_py.foxglove.scene import (
    Geometry,
    path_entity,
    pendulum_transform,
    scene,
    shell_transform,
)

__all__ = ["RobotStates", "PATH_POINTS"]

#: points kept per drawn path (the oldest go first: a message's size stays bounded)
PATH_POINTS = 4000
_PATH_STEP_M = 0.002         # a path point when the robot moved this far


class _Path:
    def __init__(self, entity_id: str, rgba: tuple[float, float, float, float]) -> None:
        self.entity_id, self.rgba = entity_id, rgba
        self.points: deque[tuple[float, float]] = deque(maxlen=PATH_POINTS)

    def add(self, x: float, y: float) -> None:
        if not (math.isfinite(x) and math.isfinite(y)):
            return
        if self.points:
            px, py = self.points[-1]
            if math.hypot(x - px, y - py) < _PATH_STEP_M:
                return
        self.points.append((x, y))


def _num(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


class RobotStates:
    """Samples of the estimate / true state / reference to channel messages.

    Parameters
    ----------
    geometry : the drawn robot's sizes; path_period_s : how often the paths are sent.
    """

    def __init__(self, geometry: Geometry | None = None, path_period_s: float = 0.5) -> None:
        self.geometry = geometry or Geometry()
        self.path_period_s = path_period_s
        self._paths = {"reference": _Path("reference_path", (0.1, 0.1, 0.1, 0.9)),
                       "estimate": _Path("estimated_path", (0.2, 0.5, 1.0, 0.9)),
                       "true": _Path("true_path", (1.0, 0.3, 0.2, 0.9))}
        self._next_paths = -math.inf

    def feed(self, t: float, estimate: Sequence[float] | None = None,
             true: Sequence[float] | None = None, reference: Sequence[float] | None = None
             ) -> list[Out]:
        """The messages of one sample at bus time ``t`` [s]; any part may be None."""
        out: list[Out] = []
        when = ns(t)
        r = self.geometry.radius
        est_q = true_q = None
        if estimate is not None:
            # imported here: the model's kernels (numba) are needed only for an estimate,
            # not to export a plain trace
            from firmware_py.model.kinematics import contact_to_quat

            e = np.asarray(estimate, dtype=float)
            est_q = contact_to_quat(e[:5])
            out.append(Out(tp.TF, shell_transform(t, tp.SHELL, e[0], e[1], r, est_q), when))
            out.append(Out(tp.ESTIMATE, _state(t, e[0], e[1], est_q, e[5:8], e[8:10], e[10:12],
                                               None), when))
            self._paths["estimate"].add(float(e[0]), float(e[1]))
        if true is not None:
            y = np.asarray(true, dtype=float)
            true_q = y[2:6]
            out.append(Out(tp.TF, shell_transform(t, tp.SHELL_TRUE, y[0], y[1], r, true_q),
                           when))
            out.append(Out(tp.TF, pendulum_transform(t, tp.SHELL_TRUE, tp.PENDULUM_TRUE,
                                                     float(y[9]), float(y[10])), when))
            # the centre's velocity when rolling without slip: omega x (0, 0, R)
            speed = r * math.hypot(float(y[6]), float(y[7]))
            out.append(Out(tp.TRUTH, _state(t, y[0], y[1], true_q, y[6:9], y[9:11], y[11:13],
                                            speed), when))
            self._paths["true"].add(float(y[0]), float(y[1]))
        if reference is not None:
            self._paths["reference"].add(float(reference[0]), float(reference[1]))
        if estimate is not None or true is not None:
            out.append(Out(tp.TRACKING, _tracking(t, estimate, true, reference, est_q, true_q),
                           when))
        if t >= self._next_paths:
            self._next_paths = t + self.path_period_s
            out.extend(self.paths(t))
        return out

    def paths(self, t: float) -> list[Out]:
        """The paths drawn so far (also the last message of a file)."""
        entities = [path_entity(t, p.entity_id, list(p.points), p.rgba)
                    for p in self._paths.values() if len(p.points) >= 2]
        return [Out(tp.PATHS, scene(entities), ns(t))] if entities else []


def _state(t: float, x: float, y: float, quat: Sequence[float], omega: Sequence[float],
           q: Sequence[float], dq: Sequence[float], speed: float | None) -> dict:
    return {"t": t, "x": _num(x), "y": _num(y), "qw": _num(quat[0]), "qx": _num(quat[1]),
            "qy": _num(quat[2]), "qz": _num(quat[3]), "wx": _num(omega[0]),
            "wy": _num(omega[1]), "wz": _num(omega[2]), "q1": _num(q[0]), "q2": _num(q[1]),
            "dq1": _num(dq[0]), "dq2": _num(dq[1]),
            "speed": None if speed is None else _num(speed)}


def _tracking(t: float, est: Sequence[float] | None, true: Sequence[float] | None,
              ref: Sequence[float] | None, est_q: np.ndarray | None,
              true_q: np.ndarray | None) -> dict:
    def dist(a: Sequence[float] | None, b: Sequence[float] | None) -> float | None:
        if a is None or b is None:
            return None
        return _num(math.hypot(float(a[0]) - float(b[0]), float(a[1]) - float(b[1])))

    att = omega = None
    if est_q is not None and true_q is not None:
        dot = abs(float(np.dot(est_q, true_q))) / max(
            float(np.linalg.norm(est_q) * np.linalg.norm(true_q)), 1e-12)
        att = _num(2.0 * math.acos(min(dot, 1.0)))
        omega = _num(float(np.linalg.norm(np.asarray(est[5:8]) - np.asarray(true[6:9]))))
    return {"t": t, "ref_x": None if ref is None else _num(float(ref[0])),
            "ref_y": None if ref is None else _num(float(ref[1])),
            "error_estimate": dist(ref, est), "error_true": dist(ref, true),
            "estimation_error": dist(est, true), "attitude_error": att, "omega_error": omega}
