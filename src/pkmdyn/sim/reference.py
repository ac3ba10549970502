"""The numpy closed loop: controllers at their rate (zero-order hold), the plant integrated at
a finer fixed step (docs/model.md §8). The reference the compiled loop (:mod:`pkmdyn.sim.compiled`)
is tested against; :func:`pkmdyn.sim.simulate` chooses between them."""

from __future__ import annotations

import re

import numpy as np
from threadpoolctl import threadpool_limits

from ..dynamics import forward_dynamics
from ..errors import ConvergenceError, InputError, SingularityError
from ..mechanisms import mechanism_for
from ..solver import SolverOptions, law_bank
from ..solver.friction import LawBank
from .integrators import INTEGRATORS
from .loop import SimulationResult, check_loop, check_state
from .plant import Plant, scaled_law

__all__ = ["simulate_numpy"]


def _plant_qdd(model, q, qd, tau, laws, we, opts, state):
    """The plant's accelerations (forward dynamics with its laws, warm-started from the last
    friction scalars in ``state``, whose largest iteration count it updates)."""
    fwd = forward_dynamics(
        model,
        q,
        qd,
        tau,
        wrench_ext=we,
        friction=laws is not None,
        laws=laws,
        options=opts,
        s_init=state["s"],
    )
    res = fwd.reactions
    state["s"] = res.scalars
    state["iters"] = max(state["iters"], int(res.iterations.max()))
    return fwd.qdd


def simulate_numpy(
    plant: Plant,
    controllers,
    traj,
    *,
    wrench_ext=None,
    dt_plant: float = 1e-4,
    method: str = "verlet",
    friction_rtol: float = 1e-10,
    progress=None,
) -> SimulationResult:
    """Closed-loop simulation of several controllers on one plant, in numpy: the ``"numpy"``
    backend of :func:`pkmdyn.sim.simulate` (every controller and every plant feature: LuGre
    friction states, drift, a command delay, force limits).

    Parameters
    ----------
    plant : Plant
    controllers : sequence of Controller, sampled at the trajectory's instants.
    traj : Trajectory
        Desired motion; uniform sampling, its step is the control period.
    wrench_ext : (6,), optional
        Constant process load on the plant [N, N·m].
    dt_plant : float
        Largest plant step [s]; the control period is split evenly.
    method : {"euler", "heun", "verlet", "rk4"}
        Plant integrator.
    friction_rtol : float
        Relative and absolute tolerance of the plant's friction fixed point on qdd.
    progress : callable(k, K), optional
        Called after each control period.

    Raises
    ------
    InputError, LimitError, SingularityError
        As :func:`pkmdyn.sim.simulate`.
    ConvergenceError, SingularityError
        The plant's dynamics cannot be solved within a control period (a pose its kinematics
        cannot reach, a singular reaction system), with the period's start time.
    """
    if method not in INTEGRATORS:
        raise InputError(f"unknown integrator '{method}' (known: {', '.join(INTEGRATORS)})")
    t, dt = check_loop(controllers, traj, dt_plant)
    sub = int(np.ceil(dt[0] / dt_plant - 1e-9))
    h = dt[0] / sub
    step = INTEGRATORS[method].period
    C = len(controllers)
    model = plant.model
    we = None if wrench_ext is None else np.broadcast_to(np.asarray(wrench_ext, float), (C, 6))
    state = {"s": None, "iters": 0}
    opts = SolverOptions(rtol=friction_rtol, atol_qdd=friction_rtol)
    laws = None if plant.laws is None else law_bank(model, plant.laws)

    def accel(q, qd, tau):
        return _plant_qdd(model, q, qd, tau, laws, we, opts, state)

    # the plant's many small linear-algebra calls run faster on one BLAS thread (measured)
    with threadpool_limits(limits=1, user_api="blas"):
        if plant.stateful or plant.drift is not None or plant.delay_s > 0:
            return _run_features(
                plant, controllers, traj, t, sub, h, step, laws, we, opts, state, method, progress
            )
        return _run(plant, controllers, traj, t, sub, h, step, accel, state, method, progress)


def _run(plant, controllers, traj, t, sub, h, step, accel, state, method, progress):
    mech = mechanism_for(plant.model)
    C = len(controllers)
    rng = np.random.default_rng(plant.seed)
    K = t.size
    q = np.repeat(traj.q[:1], C, axis=0)
    qd = np.repeat(traj.qd[:1], C, axis=0)
    nq = traj.q.shape[1]
    na = plant.model.topology.n_act
    Q = np.empty((C, K, nq))
    QD = np.empty((C, K, nq))
    TAU = np.empty((C, K, na))
    names = [c.name for c in controllers]
    sat = None if plant.force_max is None else _Saturation(plant.force_max, C, K, na)
    for k in range(K):
        check_state(mech, q, qd, t[k], names)
        Q[:, k], QD[:, k] = q, qd
        qm, qdm = q, qd
        if plant.noise > 0:
            qm = qm + rng.normal(0.0, plant.noise, qm.shape)
        if plant.quantisation > 0:
            qm = np.round(qm / plant.quantisation) * plant.quantisation
        tau = np.array([c.command(k, qm[i], qdm[i]) for i, c in enumerate(controllers)])
        TAU[:, k] = tau
        if sat is not None:
            tau = sat.clip(tau, k, t[k])
        if k == K - 1:
            break
        try:
            q, qd = step(lambda a, b, tau=tau: accel(a, b, tau), q, qd, h, sub)
        except (ConvergenceError, SingularityError) as exc:
            raise _stopped(exc, t[k], names) from None
        if not np.all(np.isfinite(q)):
            raise InputError(f"simulation diverged at t = {t[k + 1]:.6g} s (non-finite state)")
        if progress is not None:
            progress(k + 1, K)
    return SimulationResult(
        t=t,
        names=tuple(c.name for c in controllers),
        q_d=traj.q,
        q=Q,
        qd=QD,
        tau=TAU,
        method=method,
        dt_plant=h,
        plant_iterations=state["iters"],
        coordinates=mech.coordinates,
        coordinate_units=mech.coordinate_units,
        **({} if sat is None else sat.fields()),
    )


def _stopped(exc, tk, names):
    """The plant's dynamics failed within the control period from tk (a pose the kinematics
    cannot solve, a singular reaction system): the same error, located in time. The plant
    steps every controller's state at once, so the message names them all."""
    who = f"controller '{names[0]}'" if len(names) == 1 else (
        "one of the controllers " + ", ".join(f"'{n}'" for n in names)
    )
    detail = re.sub(r" at sample \d+", "", str(exc))
    return type(exc)(
        f"simulation stopped in the control period from t = {tk:.6g} s: the plant under "
        f"{who}: {detail}"
    )


class _Saturation:
    """Clips the commands to the plant's force limits and counts every clipping."""

    def __init__(self, force_max, C, K, na):
        self.fmax = np.asarray(force_max, float)
        self.applied = np.empty((C, K, na))
        self.count = np.zeros(C, dtype=int)
        self.first = np.full(C, np.nan)

    def clip(self, tau, k, tk):
        out = np.clip(tau, -self.fmax, self.fmax)
        hit = np.any(out != tau, axis=1)
        self.count += hit
        self.first[hit & np.isnan(self.first)] = tk
        self.applied[:, k] = out
        return out

    def fields(self) -> dict:
        return {
            "tau_applied": self.applied,
            "saturation_count": self.count,
            "saturation_first_t": self.first,
        }


class _AtState:
    """A stateful law frozen at the plant's current state z (C, ncols): called like a law by the
    reaction solver, it returns ``force_with_state`` and records the rates it saw."""

    def __init__(self, law, z, probe, key):
        self.law, self.z, self.probe, self.key = law, z, probe, key

    def __call__(self, load, rate):
        self.probe[self.key] = rate
        return self.law.force_with_state(self.z, load, rate)


def _run_features(
    plant, controllers, traj, t, sub, h, step, bank, we, opts, state, method, progress
):
    """The plant with friction states, drift or a command delay, one plant step at a time.

    Per plant step n (t_n = t_0 + n h): the drift scale at t_n is applied to the laws; the
    applied force is the (clipped) command held at t_n - delay (delay = m h exactly); the
    mechanical state advances one step of the integrator with the friction states z held
    (the bristle force uses z and dz/dt(z, rate) at each evaluation's rate); then z advances
    by the law's ``advance`` (LuGre: exact for the rate at the step's start held over h).
    """
    model = plant.model
    mech = mechanism_for(model)
    C = len(controllers)
    K = t.size
    na = model.topology.n_act
    md = plant.delay_s / h
    m = int(round(md))
    if abs(md - m) > 1e-6:
        raise InputError(
            f"{plant.source or 'plant'}: actuators.delay_s = {plant.delay_s:g} s is not a "
            f"multiple of the plant step {h:g} s (choose dt_plant to divide it)"
        )
    groups = () if bank is None else bank.groups
    stateful = [gi for gi, (_, law, _) in enumerate(groups) if law.n_state > 0]
    z = {gi: np.zeros((C, groups[gi][0].size)) for gi in stateful}
    probe, first = {}, {}
    drift = plant.drift

    def laws_at(scale):
        if drift is None:
            return [law for _, law, _ in groups]
        return [scaled_law(law, scale, viscous=drift.viscous) for _, law, _ in groups]

    def bank_at(laws):
        if bank is None:
            return None
        g = []
        for gi, ((cols, _, jof), law) in enumerate(zip(groups, laws, strict=True)):
            g.append((cols, _AtState(law, z[gi], probe, gi) if gi in z else law, jof))
        return LawBank(tuple(g), bank.affine, bank.laws)

    def accel(q, qd, tau, b):
        qdd = _plant_qdd(model, q, qd, tau, b, we, opts, state)
        for key, r in probe.items():
            first.setdefault(key, r)
        return qdd

    rng = np.random.default_rng(plant.seed)
    q = np.repeat(traj.q[:1], C, axis=0)
    qd = np.repeat(traj.qd[:1], C, axis=0)
    if stateful:  # start in the steady state of the initial rates
        laws0 = laws_at(drift.at(t[0]) if drift else 1.0)
        accel(q, qd, np.zeros((C, na)), bank_at(laws0))
        for gi in stateful:
            z[gi] = laws0[gi].steady_state(first[gi])
        state["s"] = None
    nq = traj.q.shape[1]
    nz = sum(z[gi].shape[1] for gi in stateful)
    Q = np.empty((C, K, nq))
    QD = np.empty((C, K, nq))
    TAU = np.empty((C, K, na))
    TAUC = np.empty((C, K, na))
    Z = np.empty((C, K, nz))
    names = [c.name for c in controllers]
    sat = None if plant.force_max is None else _Saturation(plant.force_max, C, K, na)
    for k in range(K):
        check_state(mech, q, qd, t[k], names)
        Q[:, k], QD[:, k] = q, qd
        if nz:
            Z[:, k] = np.concatenate([z[gi] for gi in stateful], axis=1)
        qm, qdm = q, qd
        if plant.noise > 0:
            qm = qm + rng.normal(0.0, plant.noise, qm.shape)
        if plant.quantisation > 0:
            qm = np.round(qm / plant.quantisation) * plant.quantisation
        tau = np.array([c.command(k, qm[i], qdm[i]) for i, c in enumerate(controllers)])
        TAU[:, k] = tau
        TAUC[:, k] = tau if sat is None else sat.clip(tau, k, t[k])
        if k == K - 1:
            break
        for j in range(sub):
            n = k * sub + j
            tau_n = TAUC[:, 0 if n < m else (n - m) // sub]
            laws = laws_at(drift.at(t[k] + j * h) if drift else 1.0)
            b = bank_at(laws)
            probe.clear()
            first.clear()
            try:
                q, qd = step(lambda a, v, tau_n=tau_n, b=b: accel(a, v, tau_n, b), q, qd, h, 1)
            except (ConvergenceError, SingularityError) as exc:
                raise _stopped(exc, t[k], names) from None
            for gi in stateful:
                z[gi] = laws[gi].advance(z[gi], None, first[gi], h)
        if not np.all(np.isfinite(q)):
            raise InputError(f"simulation diverged at t = {t[k + 1]:.6g} s (non-finite state)")
        if progress is not None:
            progress(k + 1, K)
    zj = tuple(model.joints[int(k)].name for gi in stateful for k in groups[gi][2])
    return SimulationResult(
        t=t,
        names=tuple(names),
        q_d=traj.q,
        q=Q,
        qd=QD,
        tau=TAU,
        method=method,
        dt_plant=h,
        plant_iterations=state["iters"],
        coordinates=mech.coordinates,
        coordinate_units=mech.coordinate_units,
        friction_state=Z if nz else None,
        friction_state_joints=zj,
        **({} if sat is None else sat.fields()),
    )
