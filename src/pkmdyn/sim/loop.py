"""What every closed-loop backend shares: the result type and the checks of the loop's input and
of the plant's state (:mod:`pkmdyn.sim.reference` for numpy, :mod:`pkmdyn.sim.compiled` for
numba; :func:`pkmdyn.sim.simulate` chooses between them). Imports neither backend."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError, LimitError, SingularityError
from ..table import Table, summary_html, summary_text

__all__ = ["SimulationResult", "check_loop", "check_state"]


@dataclass(frozen=True)
class SimulationResult:
    """Closed-loop time series at the control instants, one slice per controller.

    Attributes
    ----------
    t : ndarray (K,)
        Control instants [s].
    names : tuple of str
        Controller names (first axis of q, qd, tau).
    q_d : ndarray (K, nq)
        Desired q.
    q, qd : ndarray (C, K, nq)
        Simulated q and qd (units of q; per s).
    tau : ndarray (C, K, na)
        Commanded actuator forces [N] (held over each control period), as the controller
        computed them.
    method : str
        Plant integrator.
    dt_plant : float
        Plant step [s].
    plant_iterations : int
        Most friction iterations the plant used in one evaluation (the compiled backend
        counts the chord steps that reuse a Newton factorisation too, so its count can be
        higher than the numpy backend's for the same result).
    coordinates, coordinate_units : tuple of str
        Names and units of q.
    tau_applied : ndarray (C, K, na) or None
        The commands after the plant's force limit (clipped; before the transport delay), when
        the plant has a limit; None otherwise (then equal to ``tau``).
    saturation_count : ndarray (C,) int or None
        Control instants at which the limit clipped some actuator (None: no limit).
    saturation_first_t : ndarray (C,) or None
        First such instant [s] (NaN if never).
    friction_state : ndarray (C, K, nz) or None
        Internal friction states (LuGre bristle deflection [m or rad]) at the control
        instants, one column per stateful friction scalar; None for a stateless plant.
    friction_state_joints : tuple of str
        The joint of each column of ``friction_state``.
    """

    t: np.ndarray
    names: tuple[str, ...]
    q_d: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    method: str
    dt_plant: float
    plant_iterations: int
    coordinates: tuple[str, ...] = ()
    coordinate_units: tuple[str, ...] = ()
    tau_applied: np.ndarray | None = None
    saturation_count: np.ndarray | None = None
    saturation_first_t: np.ndarray | None = None
    friction_state: np.ndarray | None = None
    friction_state_joints: tuple[str, ...] = ()

    def saturation(self) -> dict:
        """Per controller: ``count`` of control instants at which the plant's actuator force
        limit clipped the command (any actuator) and ``first_t_s`` [s] (None if never).
        Empty when the plant has no force limit."""
        if self.saturation_count is None:
            return {}
        out = {}
        for c, name in enumerate(self.names):
            t0 = self.saturation_first_t[c]
            out[name] = {
                "count": int(self.saturation_count[c]),
                "first_t_s": None if np.isnan(t0) else float(t0),
            }
        return out

    @property
    def error(self) -> np.ndarray:
        """(C, K, nq) tracking error q - q_d."""
        return self.q - self.q_d[None]

    def metrics(self) -> dict:
        """Max and RMS |error| per controller and coordinate: angles in degrees (keys
        ``max_deg``, ``rms_deg``), lengths in metres (``max_m``, ``rms_m``)."""
        out = {}
        for c, name in enumerate(self.names):
            per = {}
            for i, (coord, unit) in enumerate(
                zip(self.coordinates, self.coordinate_units, strict=True)
            ):
                e = np.abs(self.error[c, :, i])
                tag = "m"
                if unit == "rad":
                    e, tag = np.rad2deg(e), "deg"
                per[coord] = {
                    f"max_{tag}": float(e.max()),
                    f"rms_{tag}": float(np.sqrt((e**2).mean())),
                }
            out[name] = per
        return out

    def to_table(self) -> Table:
        """Desired and simulated q, the errors and the commanded forces per controller."""
        tb = Table()
        tb.add("t", self.t, "s", "time (control instants, zero-order hold)")
        cu = list(zip(self.coordinates, self.coordinate_units, strict=True))
        for c, (n, u) in enumerate(cu):
            tb.add(f"{n}_d", self.q_d[:, c], u, f"desired {n}")
        for i, name in enumerate(self.names):
            for c, (n, u) in enumerate(cu):
                tb.add(f"{name}_{n}", self.q[i, :, c], u, f"simulated {n} under {name}")
            for c, (n, u) in enumerate(cu):
                if u == "rad":
                    tb.add(
                        f"{name}_err_{n}_deg",
                        np.rad2deg(self.error[i, :, c]),
                        "deg",
                        f"{n} - {n}_d under {name}",
                    )
            for a in range(self.tau.shape[2]):
                tb.add(
                    f"{name}_tau{a + 1}",
                    self.tau[i, :, a],
                    "N",
                    f"commanded actuator force {a + 1} under {name}",
                )
        return tb

    def to_pandas(self):
        """:meth:`to_table` as a pandas DataFrame (needs ``pip install 'pkmdyn[pandas]'``)."""
        return self.to_table().to_pandas()

    def _summary_rows(self) -> list[tuple[str, str]]:
        K = self.t.size
        span = f"{self.t[0]:g} to {self.t[-1]:g} s" if K else "no samples"
        rows = [
            ("controllers", ", ".join(self.names)),
            ("control instants", f"{K}, {span}"),
            ("plant", f"{self.method} at {1 / self.dt_plant:.0f} Hz (step {self.dt_plant:g} s)"),
        ]
        if K:
            for name, per in self.metrics().items():
                parts = []
                for coord, m in per.items():
                    if "max_deg" in m:
                        parts.append(f"{coord} {m['max_deg']:.3g} deg")
                    else:
                        parts.append(f"{coord} {1e3 * m['max_m']:.3g} mm")
                rows.append((f"max |error|, {name}", ", ".join(parts)))
        for name, sat in self.saturation().items():
            if sat["count"]:
                rows.append(
                    (f"force limit, {name}", f"clipped at {sat['count']} instants from "
                     f"t = {sat['first_t_s']:g} s")
                )  # fmt: skip
        return rows

    def __repr__(self) -> str:
        return summary_text("SimulationResult", self._summary_rows())

    def _repr_html_(self) -> str:
        return summary_html("SimulationResult", self._summary_rows())


def check_loop(controllers, traj, dt_plant: float):
    """The checks every closed loop makes: controllers given, a finite plant step > 0, at least
    two uniformly spaced samples. Returns (t, dt) [s]; InputError names the sample otherwise."""
    if not controllers:
        raise InputError("simulate: no controllers given")
    if not (np.isfinite(dt_plant) and dt_plant > 0):
        raise InputError(f"simulate: dt_plant must be finite and > 0 s, got {dt_plant}")
    t = np.asarray(traj.t, float)
    if t.size < 2:
        raise InputError(
            f"{traj.name or 'trajectory'}: simulation needs at least 2 samples (one control "
            f"period), got {t.size}"
        )
    dt = np.diff(t)
    if not np.allclose(dt, dt[0], rtol=1e-9, atol=1e-12):
        k = int(np.argmax(~np.isclose(dt, dt[0], rtol=1e-9, atol=1e-12))) + 1
        raise InputError(
            f"{traj.name}: sample {k} (t = {t[k]:.6g} s): control needs uniform "
            f"sampling (step {dt[k - 1]:.6g} s, expected {dt[0]:.6g} s)"
        )
    return t, dt


def check_state(mech, q, qd, tk, names) -> None:
    """Limits and singularity of every controller's plant state at time tk (vectorised).

    Raises the LimitError or SingularityError of the first controller (in ``names`` order)
    whose state (q, qd (C, nq)) leaves the workspace, with the time and the controller."""
    try:
        mech.check_limits(mech.inverse(q, qd), None, source="plant")
    except (LimitError, SingularityError) as exc:
        for i, name in enumerate(names):  # which controller (rare path: one at a time)
            try:
                mech.check_limits(mech.inverse(q[i : i + 1], qd[i : i + 1]), None, source="")
            except (LimitError, SingularityError) as one:
                detail = str(one).split(": ", 1)[-1].removeprefix("sample 0: ")
                raise type(exc)(
                    f"simulation stopped at t = {tk:.6g} s: the plant under controller "
                    f"'{name}' left its workspace: {detail}"
                ) from None
        raise
