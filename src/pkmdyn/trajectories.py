"""Trajectories in generalised coordinates: the paper's circle and user CSV files.

A :class:`Trajectory` holds sampled (t, q, q_dot, q_ddot); it is produced either with exact
derivatives (the paper circle, eq. 27) or from a CSV file differentiated by a quintic SciPy spline.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import make_interp_spline

from .errors import InputError
from .io import read_columns, validate_time
from .kinematics import mechanism_for

__all__ = ["Trajectory", "from_csv", "paper_circle", "validate_time"]


@dataclass(frozen=True)
class Trajectory:
    """Sampled motion in generalised coordinates.

    Attributes
    ----------
    t : ndarray (N,)
        Time [s], strictly increasing.
    q, qd, qdd : ndarray (N, 3)
        (alpha, beta, l4) [rad, rad, m] and first/second time derivatives.
    name : str
        Where it came from (for messages and reports).
    params : dict
        Parameters that define it (circle centre, radius, ...), JSON-ready.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    name: str = ""
    params: dict | None = None

    def until(self, duration: float) -> Trajectory:
        """The samples with t <= t[0] + duration [s]."""
        keep = self.t <= self.t[0] + duration + 1e-12
        return Trajectory(
            self.t[keep], self.q[keep], self.qd[keep], self.qdd[keep], self.name, self.params
        )

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t))) if self.t.size > 1 else 0.0


def paper_circle(
    model,
    *,
    centre=(0.0, 0.0, 1.2),
    radius: float = 0.4,
    period: float = 1.0,
    duration: float = 1.0,
    dt: float = 1e-3,
    check: bool = True,
) -> Trajectory:
    """The paper's circular path (eq. 27) of the platform centre, with exact derivatives.

    x = cx + radius cos(2 pi t / period), y = cy + radius sin(2 pi t / period), z = cz.

    Parameters
    ----------
    model : Model
    centre : (3,) [m]; radius [m]; period [s]; duration [s]; dt : sampling step [s].
    check : bool
        Check every limit of the model on the samples (LimitError otherwise).
    """
    if not (dt > 0 and duration > 0 and period > 0 and radius >= 0):
        raise InputError(
            f"paper circle: need dt, duration, period > 0 and radius >= 0 "
            f"(got dt={dt}, duration={duration}, period={period}, radius={radius})"
        )
    n = int(round(duration / dt)) + 1
    t = np.linspace(0.0, (n - 1) * dt, n)
    w = 2.0 * np.pi / period
    c, s = np.cos(w * t), np.sin(w * t)
    cx, cy, cz = (float(v) for v in centre)
    z0 = np.zeros_like(t)
    p = np.column_stack([cx + radius * c, cy + radius * s, cz + z0])
    pd = np.column_stack([-radius * w * s, radius * w * c, z0])
    pdd = np.column_stack([-radius * w**2 * c, -radius * w**2 * s, z0])
    mech = mechanism_for(model)
    q, qd, qdd = mech.from_position(p, pd, pdd)
    traj = Trajectory(
        t,
        q,
        qd,
        qdd,
        name="paper circle (eq. 27)",
        params={
            "centre_m": [cx, cy, cz],
            "radius_m": radius,
            "period_s": period,
            "duration_s": duration,
            "dt_s": dt,
        },
    )
    if check:
        mech.check_limits(mech.inverse(q, qd, qdd), t, source="paper circle")
    return traj


_Q_COLS = ("alpha", "beta", "l4")
_P_COLS = ("x", "y", "z")


def from_csv(path, model, *, check: bool = True) -> Trajectory:
    """Read a trajectory CSV: column ``t`` [s] and either ``x,y,z`` (platform centre, m) or
    ``alpha,beta,l4`` [rad, rad, m].

    Velocity and acceleration columns (``x_dot``, ``x_ddot``, ... or ``alpha_dot``, ...) are used
    when all three of a kind are present; otherwise the positions are differentiated with a
    quintic interpolating spline (``scipy.interpolate.make_interp_spline``, k = 5, or the
    highest degree the sample count allows). Lines starting with ``#`` are comments.

    Raises
    ------
    InputError
        Missing column, non-numeric, NaN or infinite value, repeated or decreasing time.
    LimitError, SingularityError
        A sample violates a limit of the model (when ``check``).
    """
    path = Path(path)
    data = read_columns(path, "trajectory", min_rows=1)
    if "t" not in data:
        raise InputError(f"{path}: missing column 't' (columns: {', '.join(data)})")
    if all(c in data for c in _Q_COLS):
        names, kind = _Q_COLS, "q"
    elif all(c in data for c in _P_COLS):
        names, kind = _P_COLS, "p"
    else:
        raise InputError(
            f"{path}: missing columns: need 'x,y,z' (m) or 'alpha,beta,l4' "
            f"(rad, rad, m); found {', '.join(data)}"
        )
    t = data["t"]
    validate_time(t, str(path))
    y = np.column_stack([data[c] for c in names])
    derivs = []
    for suffix in ("_dot", "_ddot"):
        cols = [c + suffix for c in names]
        derivs.append(
            np.column_stack([data[c] for c in cols]) if all(c in data for c in cols) else None
        )
    if derivs[0] is None or derivs[1] is None:
        k = min(5, t.size - 1)
        if k < 3:
            raise InputError(
                f"{path}: at least 4 samples are needed to differentiate, got {t.size}"
            )
        spl = make_interp_spline(t, y, k=k)
        if derivs[0] is None:
            derivs[0] = spl.derivative(1)(t)
        if derivs[1] is None:
            derivs[1] = spl.derivative(2)(t)
    yd, ydd = derivs
    mech = mechanism_for(model)
    if kind == "p":
        q, qd, qdd = mech.from_position(y, yd, ydd)
    else:
        q, qd, qdd = y, yd, ydd
    traj = Trajectory(t, q, qd, qdd, name=str(path), params={"file": str(path), "columns": kind})
    if check:
        mech.check_limits(mech.inverse(q, qd, qdd), t, source=str(path))
    return traj
