"""Built-in trajectories of the 3-UPS/UP: the paper's circle (eq. 27), exact derivatives."""

from __future__ import annotations

import numpy as np

from ..._checks import real_array, real_number
from ...errors import InputError
from ...trajectory import LazyTrajectory, Trajectory

__all__ = ["paper_circle"]


def paper_circle(
    mech,
    *,
    centre=(0.0, 0.0, 1.2),
    radius: float = 0.4,
    period: float = 1.0,
    duration: float = 1.0,
    dt: float = 1e-3,
    check: bool = True,
    lazy: bool = False,
) -> Trajectory | LazyTrajectory:
    """The paper's circular path (eq. 27) of the platform centre, with exact derivatives.

    x = cx + radius cos(2 pi t / period), y = cy + radius sin(2 pi t / period), z = cz.

    Parameters
    ----------
    mech : UpsUp
        The mechanism (``mechanism_for(model)``).
    centre : (3,) [m]
        Circle centre (cx, cy, cz), base frame.
    radius : float
        Circle radius [m].
    period : float
        Period of one revolution [s].
    duration : float
        Length of the path [s].
    dt : float
        Sampling step [s].
    check : bool
        Check every limit of the model on the samples (LimitError otherwise).
    lazy : bool
        Return a :class:`LazyTrajectory` (sampled block by block by whoever uses it, limits
        checked per block) instead of the sampled :class:`Trajectory`.
    """
    dt = real_number(dt, "paper circle: dt", unit="s")
    duration = real_number(duration, "paper circle: duration", unit="s")
    period = real_number(period, "paper circle: period", unit="s")
    radius = real_number(radius, "paper circle: radius", unit="m", strict=False)
    c = real_array(centre, "paper circle: centre", "(3,) [m]")
    if c.shape != (3,) or not np.isfinite(c).all():
        raise InputError(f"paper circle: centre must be 3 finite numbers [m], got {c.tolist()}")
    n = int(round(duration / dt)) + 1
    w = 2.0 * np.pi / period
    cx, cy, cz = (float(v) for v in c)

    def motion(t):
        c, s = np.cos(w * t), np.sin(w * t)
        z0 = np.zeros_like(t)
        p = np.column_stack([cx + radius * c, cy + radius * s, cz + z0])
        pd = np.column_stack([-radius * w * s, radius * w * c, z0])
        pdd = np.column_stack([-radius * w**2 * c, -radius * w**2 * s, z0])
        return mech.from_task(p, pd, pdd)

    last = (n - 1) * dt
    path = LazyTrajectory(
        n,
        last / (n - 1) if n > 1 else dt,
        last,
        motion,
        name="paper circle (eq. 27)",
        params={
            "centre_m": [cx, cy, cz],
            "radius_m": radius,
            "period_s": period,
            "duration_s": duration,
            "dt_s": dt,
        },
        mechanism=mech if check else None,
        source="paper circle",
    )
    return path if lazy else path.eager()
