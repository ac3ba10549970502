"""Sampled motion in generalised coordinates, and the differentiation of sampled positions.

A :class:`Trajectory` holds (t, q, q_dot, q_ddot). Mechanisms make built-in paths with exact
derivatives (:meth:`pkmdyn.mechanisms.Mechanism.path`), also as a :class:`LazyTrajectory`
evaluated block by block for runs of any length; files are read at the edge
(:func:`pkmdyn.io.read_trajectory`), their positions differentiated here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from math import factorial, sqrt
from typing import Any

import numpy as np
from scipy.interpolate import make_interp_spline

from ._checks import finite_rows, real_array
from .errors import InputError

__all__ = [
    "DERIVATIVE_ATOL",
    "DERIVATIVE_RTOL",
    "MAX_TIME",
    "MIN_SAMPLES_PER_REVERSAL",
    "NOISE_TOLERANCE",
    "Derivatives",
    "LazyTrajectory",
    "Trajectory",
    "check_derivative_columns",
    "derivatives",
    "differentiate",
    "noise_floor",
    "savgol_window",
    "validate_time",
    "zero_crossings",
]

#: largest 3-sigma acceleration noise accepted, as a fraction of max(peak |acceleration| of
#: the coordinates of one unit, 1 unit/s²): about 1 % of the actuator forces on the paper case
NOISE_TOLERANCE = 0.01
#: largest |time| [s] accepted in a trajectory (about 31 years; beyond, powers of the step
#: overflow)
MAX_TIME = 1e9
#: fewest samples between two velocity reversals of a coordinate
MIN_SAMPLES_PER_REVERSAL = 10
#: std of the 1st and 2nd derivative of the quintic interpolating spline through unit white
#: noise at unit spacing (measured on 4000 samples, away from the ends)
SPLINE_NOISE_GAIN = (1.36, 4.80)
#: derivative columns given with positions must match the derivative of the positions'
#: interpolating spline within DERIVATIVE_RTOL x the column's range, plus 3 x the spline's 3-sigma
#: noise from the positions' noise floor, plus DERIVATIVE_ATOL (units of the column)
DERIVATIVE_RTOL = 1e-3
DERIVATIVE_ATOL = 1e-6
#: order of the Savitzky-Golay polynomial used by ``smooth_hz``
SAVGOL_ORDER = 4
_DIFF_ORDER = 6


@dataclass(frozen=True)
class Trajectory:
    """Sampled motion in generalised coordinates.

    Attributes
    ----------
    t : ndarray (N,)
        Time [s], strictly increasing.
    q, qd, qdd : ndarray (N, nq)
        Generalised coordinates (the mechanism's units, e.g. rad and m) and their first and
        second time derivatives.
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

    def __post_init__(self):
        """Convert the arrays to C-contiguous float64 and check them: t (N,) finite and
        strictly increasing, q, qd, qdd (N, nq) of one shape and finite (InputError naming the
        argument and the sample). N = 0 is allowed (its users refuse it with their context)."""
        what = f"Trajectory {self.name!r}: " if self.name else "Trajectory: "
        if not isinstance(self.name, str):
            raise InputError(f"{what}name must be a str, got {type(self.name).__name__}")
        if self.params is not None and not isinstance(self.params, dict):
            raise InputError(
                f"{what}params must be a dict or None, got {type(self.params).__name__}"
            )
        t = real_array(self.t, f"{what}t", "(N,) [s]")
        if t.ndim != 1:
            raise InputError(f"{what}t must have shape (N,) [s], got {t.shape}")
        finite_rows(t, f"{what}t")
        step = np.diff(t)
        if (step <= 0).any():
            k = int(np.argmax(step <= 0)) + 1
            raise InputError(
                f"{what}t must be strictly increasing: sample {k} (t = {t[k]:.9g} s) follows "
                f"t = {t[k - 1]:.9g} s"
            )
        object.__setattr__(self, "t", t)
        shape = None
        for key in ("q", "qd", "qdd"):
            a = real_array(getattr(self, key), f"{what}{key}", "(N, nq)")
            if a.ndim != 2 or a.shape[0] != t.size or (shape is not None and a.shape != shape):
                want = f"({t.size}, {'nq' if shape is None else shape[1]})"
                raise InputError(
                    f"{what}{key} must have shape {want} (one row per sample of t, like q), "
                    f"got {a.shape}"
                )
            finite_rows(a, f"{what}{key}")
            shape = a.shape
            object.__setattr__(self, key, a)

    def until(self, duration: float) -> Trajectory:
        """The samples with t <= t[0] + duration [s].

        ``params`` records what was kept: ``duration_s`` becomes the kept length [s] (the
        full one moves to ``full_duration_s``), so a summary states what ran.

        Raises InputError for a duration that is not finite and > 0, or that keeps fewer than
        two samples.
        """
        name = self.name or "trajectory"
        if not np.isfinite(duration) or duration <= 0:
            raise InputError(f"{name}: duration must be finite and > 0 s, got {duration}")
        if self.t.size == 0:
            raise InputError(f"{name}: no samples")
        keep = self.t <= self.t[0] + duration + 1e-12
        if keep.sum() < 2:
            raise InputError(
                f"{name}: duration {duration:g} s is shorter than one sampling step ({self.dt:g} s)"
            )
        t = self.t[keep]
        params = dict(self.params or {})
        if t.size < self.t.size:
            params.setdefault("full_duration_s", params.get("duration_s", self.duration))
            params["duration_s"] = float(t[-1] - t[0])
        return Trajectory(
            t, self.q[keep], self.qd[keep], self.qdd[keep], self.name, params or self.params
        )

    @property
    def dt(self) -> float:
        return float(np.median(np.diff(self.t))) if self.t.size > 1 else 0.0

    @property
    def size(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    def block(self, a: int, b: int):
        """Samples a..b-1: (t, q, qd, qdd), views."""
        return self.t[a:b], self.q[a:b], self.qd[a:b], self.qdd[a:b]

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s] (0 for fewer than two samples)."""
        return float(self.t[-1] - self.t[0]) if self.t.size > 1 else 0.0


@dataclass(frozen=True)
class LazyTrajectory:
    """A path known in closed form, sampled on demand: memory is set by the block asked for,
    not by the number of samples.

    Sample k (0 <= k < n) is at t_k = k step [s], the last exactly at ``last`` (the grid of
    ``np.linspace(0, last, n)`` when step = last / (n - 1)); its motion is ``motion(t_k)``,
    so a block and the whole path give the same numbers sample for sample.

    Attributes
    ----------
    n : int
        Number of samples (>= 2).
    step : float
        Sampling step [s].
    last : float
        Time of the last sample [s].
    motion : callable
        ``motion(t)`` for times t (m,) [s] -> (q, qd, qdd), each (m, nq), in the units of q.
    name, params
        As :class:`Trajectory`.
    mechanism : Mechanism, optional
        Whose limits every sample must respect; whoever evaluates the path checks each block
        (:meth:`check`), :meth:`eager` checks the whole path. None: not checked.
    source : str
        Name of the path in limit messages.
    """

    n: int
    step: float
    last: float
    motion: Callable = field(repr=False)
    name: str = ""
    params: dict | None = None
    mechanism: Any = field(default=None, repr=False, compare=False)
    source: str = "trajectory"

    def __post_init__(self):
        what = f"LazyTrajectory {self.name!r}" if self.name else "LazyTrajectory"
        if isinstance(self.n, bool) or not isinstance(self.n, int | np.integer) or self.n < 1:
            raise InputError(f"{what}: n must be an integer >= 1, got {self.n!r}")
        for key in ("step", "last"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int | float | np.floating | np.integer):
                raise InputError(f"{what}: {key} must be a number [s], got {v!r}")
        if not (np.isfinite(self.step) and self.step > 0):
            raise InputError(f"{what}: step must be finite and > 0 s, got {self.step}")
        if not (np.isfinite(self.last) and 0 <= self.last <= MAX_TIME):
            raise InputError(f"{what}: last must be in [0, {MAX_TIME:g}] s, got {self.last}")
        if not callable(self.motion):
            raise InputError(f"{what}: motion must be callable t -> (q, qd, qdd)")

    @property
    def size(self) -> int:
        """Number of samples."""
        return int(self.n)

    @property
    def dt(self) -> float:
        """Sampling step [s]."""
        return float(self.step)

    @property
    def duration(self) -> float:
        """Time of the last sample minus the first [s]."""
        return float(self.last)

    def times(self, k) -> np.ndarray:
        """Times [s] of the sample indices ``k`` (int array)."""
        k = np.asarray(k)
        t = k.astype(float) * self.step + 0.0
        t[k == self.n - 1] = self.last
        return t

    def samples(self, k):
        """(t, q, qd, qdd) at the sample indices ``k`` (int array)."""
        t = self.times(k)
        q, qd, qdd = self.motion(t)
        return t, q, qd, qdd

    def block(self, a: int, b: int):
        """Samples a..b-1: (t, q, qd, qdd)."""
        return self.samples(np.arange(a, min(b, self.n)))

    def check(self, kin, t, index=0) -> None:
        """The mechanism's limits on evaluated samples (their kinematics ``kin`` and times
        ``t``); ``index`` (offset or int array) maps them to the path's sample numbers, which
        the LimitError / SingularityError message names. Nothing without a mechanism."""
        if self.mechanism is not None:
            self.mechanism.check_samples(kin, t, source=self.source, index=index)

    def precheck(self, samples: int = 10_001) -> None:
        """Check the limits on about ``samples`` evenly spread samples (and the last), so that
        a path that leaves the workspace fails at once rather than after most of a long run;
        the full check still runs block by block (:meth:`check`)."""
        if self.mechanism is None:
            return
        stride = max(1, -(-self.n // samples))
        k = np.unique(np.r_[np.arange(0, self.n, stride), self.n - 1])
        t, q, qd, qdd = self.samples(k)
        self.check(self.mechanism.inverse(q, qd, qdd), t, index=k)

    def eager(self) -> Trajectory:
        """The whole path as a :class:`Trajectory` (limits checked block by block when a
        mechanism is set)."""
        t, q, qd, qdd = self.block(0, self.n)
        if self.mechanism is not None:
            self.mechanism.check_path(q, qd, qdd, t, source=self.source)
        return Trajectory(t, q, qd, qdd, name=self.name, params=self.params)


def validate_time(t: np.ndarray, source: str) -> None:
    """Raise InputError unless ``t`` is finite, within ±MAX_TIME s and strictly increasing
    (names the sample)."""
    bad = ~np.isfinite(t)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InputError(f"{source}: column 't', sample {k}: value {t[k]} is not finite")
    bad = np.abs(t) > MAX_TIME
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InputError(
            f"{source}: column 't', sample {k}: {t[k]:g} s is beyond the limit of "
            f"±{MAX_TIME:g} s (times in seconds?)"
        )
    if t.size < 2:
        raise InputError(f"{source}: column 't': at least 2 samples are needed, got {t.size}")
    step = np.diff(t)
    bad = step <= 0
    if np.any(bad):
        k = int(np.argmax(bad)) + 1
        kind = "repeated" if step[k - 1] == 0 else "decreasing"
        raise InputError(
            f"{source}: column 't', sample {k} (t = {t[k]:.9g} s): {kind} time "
            f"(previous t = {t[k - 1]:.9g} s); times must increase strictly"
        )


def noise_floor(t: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Standard deviation of the sample noise of each column of ``y`` (units of y).

    Estimated from the 6th divided differences scaled to the median step h
    (6! h^6 f[t_i..t_i+6]): a smooth signal contributes h^6 y^(6), negligible at any
    reasonable sampling, while white noise (or rounding to a resolution r, sigma = r/sqrt(12))
    of std sigma gives a variance C(12, 6) sigma². The estimate is the RMS over the samples
    (conservative: a signal too coarse for the estimate counts as noise). Zero with fewer than
    8 samples.
    """
    y = np.asarray(y, float).reshape(t.size, -1)
    k = _DIFF_ORDER
    if t.size < k + 2:
        return np.zeros(y.shape[1])
    h = float(np.median(np.diff(t)))
    d = y
    for j in range(1, k + 1):
        d = (d[1:] - d[:-1]) / (t[j:] - t[:-j])[:, None]
    d = d * factorial(k) * h**k
    binom = factorial(2 * k) / factorial(k) ** 2
    return np.sqrt(np.mean(d**2, axis=0) / binom)


def savgol_window(cutoff_hz: float, dt: float, *, order: int = SAVGOL_ORDER) -> int:
    """Odd window length (samples) whose Savitzky-Golay smoother of ``order`` has its -3 dB
    point (|H| = 1/sqrt 2) at ``cutoff_hz`` for the sampling step ``dt`` [s]."""
    from scipy.signal import savgol_coeffs

    def gain(w, f=cutoff_hz):
        c = savgol_coeffs(w, order)
        k = np.arange(w) - w // 2
        return abs(np.sum(c * np.exp(-2j * np.pi * f * dt * k)))

    lo = 2 * (order // 2) + 3  # the shortest odd window longer than order + 1
    if gain(lo) < 1 / sqrt(2):
        f = np.linspace(0, 0.5 / dt, 2001)
        fmax = f[np.argmax([gain(lo, x) < 1 / sqrt(2) for x in f])]
        raise InputError(
            f"--smooth {cutoff_hz:g} Hz: the cutoff must be below {fmax:.3g} Hz for a "
            f"sampling step of {dt:g} s"
        )
    hi = lo
    while gain(hi) >= 1 / sqrt(2):
        hi = 2 * hi + 1
        if hi > 10_000_001:
            raise InputError(f"--smooth {cutoff_hz:g} Hz: cutoff too low")
    while hi - lo > 2:  # gain(lo) >= 1/sqrt2 > gain(hi), both odd
        mid = (lo + hi) // 2
        mid += 1 - mid % 2
        if mid in (lo, hi):
            break
        if gain(mid) >= 1 / sqrt(2):
            lo = mid
        else:
            hi = mid
    return hi


@dataclass(frozen=True)
class Derivatives:
    """Positions and their time derivatives estimated from samples.

    Attributes
    ----------
    y, yd, ydd : ndarray (N, m)
        Positions (smoothed when ``info['smooth_hz']`` is set) [u], rates [u/s],
        accelerations [u/s²].
    info : dict
        JSON-ready record of the method: ``method`` ("quintic interpolating spline" or
        "Savitzky-Golay"), ``smooth_hz``, ``window_samples``, ``noise_floor`` per column [u],
        ``acceleration_noise_3sigma`` per column [u/s²], ``noise_limit`` per column [u/s²].
    """

    y: np.ndarray
    yd: np.ndarray
    ydd: np.ndarray
    info: dict = field(default_factory=dict)


def derivatives(
    t: np.ndarray,
    y: np.ndarray,
    *,
    source: str = "trajectory",
    names=None,
    units=None,
    smooth_hz: float | None = None,
    check: bool = True,
) -> Derivatives:
    """First and second time derivatives of sampled positions, with an honest noise check.

    Without ``smooth_hz`` the positions are interpolated by a quintic spline
    (``scipy.interpolate.make_interp_spline``), which is exact for smooth data but turns
    sample noise or rounding of std sigma into acceleration noise of std 4.8 sigma / h² (h the
    step). With ``smooth_hz`` a Savitzky-Golay filter of order 4 whose -3 dB cutoff is
    ``smooth_hz`` [Hz] gives the positions and derivatives (uniform sampling needed).

    When ``check``: the 3-sigma acceleration noise predicted from :func:`noise_floor` must be
    below :data:`NOISE_TOLERANCE` x max(peak |acceleration| of the columns of that unit,
    1 unit/s²), and every coordinate must have at least :data:`MIN_SAMPLES_PER_REVERSAL`
    samples between two velocity reversals; InputError otherwise, saying what to do.

    Parameters
    ----------
    t : ndarray (N,)
        Strictly increasing times [s].
    y : ndarray (N, m)
        Samples (unit u per column).
    names, units : sequence of str, optional
        Column names and units for messages and for grouping the noise limit by unit.
    smooth_hz : float, optional
        Smoothing cutoff [Hz] (> 0).
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float).reshape(t.size, -1)
    m = y.shape[1]
    names = list(names) if names is not None else [f"column {c}" for c in range(m)]
    units = list(units) if units is not None else ["u"] * m
    if t.size < 4:
        raise InputError(f"{source}: at least 4 samples are needed to differentiate, got {t.size}")
    h = float(np.median(np.diff(t)))
    sigma = noise_floor(t, y)
    info: dict = {"noise_floor": {n: float(s) for n, s in zip(names, sigma, strict=True)}}
    if smooth_hz is None:
        k = min(5, t.size - 1)
        spl = make_interp_spline(t, y, k=k)
        ys, yd, ydd = y, spl.derivative(1)(t), spl.derivative(2)(t)
        noise_acc = 3 * SPLINE_NOISE_GAIN[1] * sigma / h**2
        noise_vel = 3 * SPLINE_NOISE_GAIN[0] * sigma / h
        info["method"] = f"interpolating spline of degree {k}"
    else:
        ys, yd, ydd, noise_vel, noise_acc, w = _savgol(t, y, h, sigma, smooth_hz, source)
        info.update(
            method=f"Savitzky-Golay, order {SAVGOL_ORDER}",
            smooth_hz=float(smooth_hz),
            window_samples=int(w),
            window_s=float(w * h),
        )
    peak = np.abs(ydd).max(axis=0)
    limit = np.empty(m)
    for u in set(units):
        cols = [c for c in range(m) if units[c] == u]
        limit[cols] = NOISE_TOLERANCE * max(peak[cols].max(), 1.0)
    info["acceleration_noise_3sigma"] = {n: float(v) for n, v in zip(names, noise_acc, strict=True)}
    info["noise_limit"] = {n: float(v) for n, v in zip(names, limit, strict=True)}
    if check:
        _check_reversals(t, ys, yd, noise_vel, names, source, h)
        bad = np.flatnonzero(noise_acc > limit)
        if bad.size:
            c = int(bad[np.argmax(noise_acc[bad] / limit[bad])])
            u = units[c]
            what = (
                f"with --smooth {smooth_hz:g} Hz; lower the cutoff"
                if smooth_hz is not None
                else "from the quintic interpolating spline; give --smooth HZ (a cutoff well "
                "above the motion's frequencies, e.g. 20) to smooth the positions"
            )
            raise InputError(
                f"{source}: column '{names[c]}': position noise or rounding of "
                f"{sigma[c]:.3g} {u} (std) at a step of {h:.3g} s gives an acceleration noise "
                f"of {noise_acc[c]:.3g} {u}/s² (3 sigma), above the limit {limit[c]:.3g} "
                f"{u}/s² ({100 * NOISE_TOLERANCE:g} % of the peak acceleration) {what}"
            )
    return Derivatives(ys, yd, ydd, info)


def check_derivative_columns(
    t: np.ndarray,
    y: np.ndarray,
    given: dict,
    *,
    source: str = "trajectory",
    names=None,
    units=None,
) -> dict:
    """Refuse rate or acceleration columns that contradict the positions they come with.

    Each given derivative is compared with the same derivative of the quintic interpolating
    spline of the positions ``y``; a sample differing by more than
    ``DERIVATIVE_RTOL * range + 3 * (3-sigma spline noise) + DERIVATIVE_ATOL`` (the range of
    the column and of the spline's derivative, whichever is larger; the noise from
    :func:`noise_floor` of the positions) is an InputError naming the column, the sample, both
    values and the tolerance. Fewer than 6 samples cannot be judged: nothing is checked.

    Parameters
    ----------
    t : ndarray (N,)
        Strictly increasing times [s].
    y : ndarray (N, m)
        Positions (unit u per column).
    given : dict
        ``{1: yd or None, 2: ydd or None}``: the file's rates [u/s] and accelerations [u/s²].
    names, units : sequence of str, optional
        Position column names and units, for the messages.

    Returns
    -------
    dict
        JSON-ready record: the tolerance used and the largest deviation per column.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float).reshape(t.size, -1)
    m = y.shape[1]
    names = list(names) if names is not None else [f"column {c}" for c in range(m)]
    units = list(units) if units is not None else ["u"] * m
    if t.size < 6 or all(g is None for g in given.values()):
        return {"checked": False}
    h = float(np.median(np.diff(t)))
    sigma = noise_floor(t, y)
    spl = make_interp_spline(t, y, k=5)
    record: dict = {
        "checked": True,
        "rtol_of_range": DERIVATIVE_RTOL,
        "atol": DERIVATIVE_ATOL,
        "largest_deviation": {},
    }
    for order, suffix, per in ((1, "_dot", "/s"), (2, "_ddot", "/s²")):
        g = given.get(order)
        if g is None:
            continue
        g = np.asarray(g, float).reshape(t.size, m)
        ref = spl.derivative(order)(t)
        span = np.maximum(np.ptp(g, axis=0), np.ptp(ref, axis=0))
        noise = 3 * (3 * SPLINE_NOISE_GAIN[order - 1] * sigma / h**order)
        tol = DERIVATIVE_RTOL * span + noise + DERIVATIVE_ATOL
        dev = np.abs(g - ref)
        for c in range(m):
            record["largest_deviation"][names[c] + suffix] = float(dev[:, c].max())
        bad = dev > tol
        if bad.any():
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            c = int(np.flatnonzero(bad[k])[0])
            u = units[c] + per
            raise InputError(
                f"{source}: column '{names[c]}{suffix}', sample {k} (t = {t[k]:.9g} s): "
                f"{g[k, c]:.6g} {u} contradicts the positions '{names[c]}', whose spline gives "
                f"{ref[k, c]:.6g} {u} (tolerance {tol[c]:.3g} {u}: {DERIVATIVE_RTOL:g} of the "
                f"column's range + the positions' noise + {DERIVATIVE_ATOL:g}); correct the "
                "column or leave it out to differentiate the positions"
            )
    return record


def _savgol(t, y, h, sigma, smooth_hz, source):
    from scipy.signal import savgol_coeffs, savgol_filter

    if not np.isfinite(smooth_hz) or smooth_hz <= 0:
        raise InputError(f"--smooth must be a finite cutoff > 0 Hz, got {smooth_hz}")
    dev = np.abs(np.diff(t) - h).max()
    if dev > 1e-6 * h + 1e-12:
        raise InputError(
            f"{source}: --smooth needs uniform sampling (steps differ by up to {dev:.3g} s "
            f"from the median {h:.3g} s)"
        )
    w = savgol_window(smooth_hz, h)
    if w > t.size:
        raise InputError(
            f"{source}: --smooth {smooth_hz:g} Hz needs a window of {w} samples "
            f"({w * h:.3g} s) but the path has {t.size}; raise the cutoff"
        )
    kw = dict(window_length=w, polyorder=SAVGOL_ORDER, axis=0, mode="interp")
    ys = savgol_filter(y, deriv=0, **kw)
    yd = savgol_filter(y, deriv=1, delta=h, **kw)
    ydd = savgol_filter(y, deriv=2, delta=h, **kw)
    g1 = np.linalg.norm(savgol_coeffs(w, SAVGOL_ORDER, deriv=1, delta=h))
    g2 = np.linalg.norm(savgol_coeffs(w, SAVGOL_ORDER, deriv=2, delta=h))
    return ys, yd, ydd, 3 * g1 * sigma, 3 * g2 * sigma, w


def _check_reversals(t, y, yd, noise_vel, names, source, h):
    """InputError when a coordinate's velocity reverses twice within too few samples (a
    constant coordinate, whose spline rate is rounding noise, has no reversals)."""
    for c in range(yd.shape[1]):
        if np.ptp(y[:, c]) <= 1e-12 * max(1.0, float(np.abs(y[:, c]).max())):
            continue
        v = yd[:, c]
        eps = max(0.05 * float(np.abs(v).max()), float(noise_vel[c]), 1e-12)
        z = zero_crossings(t, v, eps=eps)
        if z.size < 2:
            continue
        gaps = np.diff(z)
        k = int(np.argmin(gaps))
        n = gaps[k] / h
        if n < MIN_SAMPLES_PER_REVERSAL:
            raise InputError(
                f"{source}: column '{names[c]}': under-sampled: the velocity reverses at "
                f"t = {z[k]:.6g} s and {z[k + 1]:.6g} s, only {n:.1f} samples apart; sample at "
                f"least {MIN_SAMPLES_PER_REVERSAL} per reversal (dt <= "
                f"{gaps[k] / MIN_SAMPLES_PER_REVERSAL:.3g} s)"
            )


def differentiate(t: np.ndarray, y: np.ndarray, *, source: str = "trajectory", **kw):
    """First and second time derivatives of sampled positions (see :func:`derivatives`, which
    also returns the smoothed positions and the noise record).

    Returns
    -------
    yd, ydd : ndarray (N, m)
        [u/s] and [u/s²].
    """
    d = derivatives(t, y, source=source, **kw)
    return d.yd, d.ydd


def zero_crossings(t: np.ndarray, x: np.ndarray, *, eps: float = 1e-9) -> np.ndarray:
    """Times [s] at which ``x`` changes sign (linear interpolation between samples)."""
    s = np.where(np.abs(x) < eps, 0.0, np.sign(x))
    nz = np.flatnonzero(s)
    a, b = nz[:-1], nz[1:]
    change = s[a] != s[b]
    a, b = a[change], b[change]
    k = np.where(b - a > 1, b - 1, a)
    x0, x1 = x[k], x[k + 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = t[k] + (t[k + 1] - t[k]) * x0 / (x0 - x1)
    return np.where(x1 != x0, z, t[k]).astype(float)
