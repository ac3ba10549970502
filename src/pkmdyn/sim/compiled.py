"""Closed-loop simulation as one compiled (numba) loop: the same results as
:func:`pkmdyn.sim.simulate` (to round-off), many times faster.

Every controller's whole closed loop — the feedforward + PD command at the control instants
with zero-order hold, the plant's integrator sub-steps and, per evaluation, the friction-
converged forward dynamics (kinematics at (q, qd, 0) and at the nq unit velocities, the
spanning-tree solve, Newton on the friction scalars warm-started from the previous
evaluation) — runs in one ``@njit`` function over arrays; the controllers run in parallel.
The measurement noise is drawn beforehand in numpy with the same generator sequence as
:func:`pkmdyn.sim.simulate` (one ``rng.normal(0, noise, (C, nq))`` per control instant), so
the results match. Limits are checked on the recorded states afterwards (vectorised), with
the same message and first instant as the numpy path (generic machines: a compiled screen
clears the states far from every limit first). Needs numba, a mechanism with
compiled kinematics (``dynamics.solver.KINEMATICS``: every machine in the generic form, and the
3-UPS/UP and 6-UPS closed forms) and :class:`~pkmdyn.sim.FeedforwardPD` controllers.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConvergenceError, InputError, LimitError, SingularityError
from ..mechanisms import mechanism_for
from ..solver import SolverOptions
from .controllers import FeedforwardPD
from .integrators import INTEGRATORS
from .loop import SimulationResult, check_loop, check_state
from .plant import Plant

__all__ = ["METHOD_CODES", "simulate_compiled"]

#: integrator name -> code of the compiled loop
METHOD_CODES = {"euler": 0, "heun": 1, "verlet": 2, "rk4": 3}

ST_OK, ST_SINGULAR, ST_NOT_CONVERGED, ST_DIVERGED = 0, 1, 2, 3

try:  # the compiled loop is optional: without numba only the numpy simulate works
    from .._jit import njit, prange
    from ..dynamics.solver import HAVE_NUMBA

    if HAVE_NUMBA:
        from ..dynamics.solver import _ks_size, fd_composed
except ImportError:  # pragma: no cover - exercised only without numba
    HAVE_NUMBA = False


if HAVE_NUMBA:

    @njit(cache=True)
    def _accel(
        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
        fric_local, law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts, kind, geo,
        idx, q, qd, tau, wext, has_ext, friction, s, mot, Jcom, wk, out, info, stat,
    ):  # fmt: skip
        fd_composed(
            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
            fric_local, law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts, kind,
            geo, idx, q, qd, tau, wext, has_ext, friction, s, mot, Jcom, wk, out, info,
        )  # fmt: skip
        if info[0] > stat[2]:
            stat[2] = info[0]
        if info[1] != 0:
            return info[1]
        for i in range(out.shape[0]):
            if not np.isfinite(out[i]):
                return 1
        return 0

    @njit(cache=True, parallel=True)
    def _run_compiled(
        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
        law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts, kind, geo, idx,
        k0, k1, qs, qds, ss, tau_ff, JinvT, q_d, qd_d, kp, kv, noise, has_noise, quant,
        wext, has_ext, friction, method, sub_n, h, Q, QD, TAU, stat, ws,
    ):  # fmt: skip
        """Control instants k0 <= k < k1 of every controller c (in parallel); state qs, qds
        (C, nq) and friction scalars ss (C, nf) in and out; stat (C, 3) = (instant of a
        failure or -1, status, most friction solves)."""
        C, K, nq = Q.shape
        na = TAU.shape[2]
        nb = dims[0]
        for c in prange(C):
            if stat[c, 1] != 0:
                continue
            wk = np.zeros(ws)
            mot = np.zeros(nb * 48 + 2 * nq + _ks_size(kind, idx))
            Jcom = np.zeros((nb, 6, nq))
            q = qs[c]
            qd = qds[c]
            s = ss[c]
            st = stat[c]
            info = np.zeros(2, dtype=np.int64)
            tau = np.zeros(na)
            tq = np.zeros(nq)
            qm = np.zeros(nq)
            a0 = np.zeros(nq)
            a1 = np.zeros(nq)
            a2 = np.zeros(nq)
            a3 = np.zeros(nq)
            x1 = np.zeros(nq)
            v1 = np.zeros(nq)
            x2 = np.zeros(nq)
            v2 = np.zeros(nq)
            x3 = np.zeros(nq)
            v3 = np.zeros(nq)
            for k in range(k0, k1):
                for i in range(nq):
                    Q[c, k, i] = q[i]
                    QD[c, k, i] = qd[i]
                    x = q[i]
                    if has_noise:
                        x = x + noise[k, c, i]
                    if quant > 0.0:
                        x = np.rint(x / quant) * quant
                    qm[i] = x
                for i in range(nq):
                    tq[i] = kp[c, i] * (q_d[c, k, i] - qm[i]) + kv[c, i] * (qd_d[c, k, i] - qd[i])
                for a in range(na):
                    acc = 0.0
                    for i in range(nq):
                        acc += JinvT[c, k, a, i] * tq[i]
                    tau[a] = tau_ff[c, k, a] + acc
                    TAU[c, k, a] = tau[a]
                if k == K - 1:
                    break
                bad = 0
                if method == 2:  # velocity Verlet with a velocity predictor
                    bad = _accel(
                        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                        fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts, cmat,
                        gsel, fopts, kind, geo, idx, q, qd, tau, wext, has_ext, friction, s, mot,
                        Jcom, wk, a0, info, st,
                    )  # fmt: skip
                    for _ in range(sub_n):
                        if bad != 0:
                            break
                        for i in range(nq):
                            x1[i] = q[i] + h * qd[i] + 0.5 * h * h * a0[i]
                            v1[i] = qd[i] + h * a0[i]
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, x1, v1, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a1, info, st,
                        )  # fmt: skip
                        for i in range(nq):
                            qd[i] = qd[i] + 0.5 * h * (a0[i] + a1[i])
                            q[i] = x1[i]
                            a0[i] = a1[i]
                elif method == 1:  # Heun
                    for _ in range(sub_n):
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, q, qd, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a0, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):
                            x1[i] = q[i] + h * qd[i]
                            v1[i] = qd[i] + h * a0[i]
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, x1, v1, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a1, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):
                            q[i] = q[i] + 0.5 * h * (qd[i] + v1[i])
                            qd[i] = qd[i] + 0.5 * h * (a0[i] + a1[i])
                elif method == 0:  # semi-implicit Euler
                    for _ in range(sub_n):
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, q, qd, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a0, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):
                            qd[i] = qd[i] + h * a0[i]
                            q[i] = q[i] + h * qd[i]
                else:  # classical Runge-Kutta
                    for _ in range(sub_n):
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, q, qd, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a0, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):  # k2: state q + h/2 k1v, velocity k2v
                            x1[i] = q[i] + 0.5 * h * qd[i]
                            v1[i] = qd[i] + 0.5 * h * a0[i]
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, x1, v1, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a1, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):
                            x2[i] = q[i] + 0.5 * h * v1[i]
                            v2[i] = qd[i] + 0.5 * h * a1[i]
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, x2, v2, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a2, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):
                            x3[i] = q[i] + h * v2[i]
                            v3[i] = qd[i] + h * a2[i]
                        bad = _accel(
                            dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local,
                            fric_i, fric_local, law, cut_i, cut_local, body, gravity, opts,
                            cmat, gsel, fopts, kind, geo, idx, x3, v3, tau, wext, has_ext, friction,
                            s, mot, Jcom, wk, a3, info, st,
                        )  # fmt: skip
                        if bad != 0:
                            break
                        for i in range(nq):
                            qn = q[i] + h / 6 * (qd[i] + 2 * v1[i] + 2 * v2[i] + v3[i])
                            qd[i] = qd[i] + h / 6 * (a0[i] + 2 * a1[i] + 2 * a2[i] + a3[i])
                            q[i] = qn
                if bad != 0:
                    st[0] = k
                    st[1] = bad
                    break
                for i in range(nq):
                    if not np.isfinite(q[i]):
                        bad = ST_DIVERGED
                if bad != 0:
                    st[0] = k
                    st[1] = bad
                    break


def _controller_arrays(controllers, K: int, nq: int, na: int):
    for c in controllers:
        if not isinstance(c, FeedforwardPD):
            raise InputError(
                f"controller '{getattr(c, 'name', c)}': the compiled simulation supports "
                "FeedforwardPD controllers only; use backend='numpy'"
            )
        if c.q_d.shape != (K, nq) or c.tau_ff.shape != (K, na) or c.JinvT.shape != (K, na, nq):
            raise InputError(
                f"controller '{c.name}': sampled at {c.q_d.shape[0]} instants with "
                f"{c.q_d.shape[1:]} coordinates, the trajectory has {K} instants and {nq}"
            )

    def st(f):
        return np.ascontiguousarray(np.stack([np.asarray(f(c), float) for c in controllers]))

    return (
        st(lambda c: c.tau_ff),
        st(lambda c: c.JinvT),
        st(lambda c: c.q_d),
        st(lambda c: c.qd_d),
        st(lambda c: c.gains.kp),
        st(lambda c: c.gains.kv),
    )


def _first_bad_instant(mech, Q, QD, k_end: int) -> int | None:
    """The first control instant <= k_end at which some controller's state violates a limit
    (None: none): by bisection on vectorised checks of prefixes, or, for a mechanism with a
    compiled screen (``screen_limits``: the generic loop closure, whose numpy check costs
    more than the loop), by the exact check at the instants the screen cannot clear only."""
    nq = Q.shape[2]

    def bad(qq, vv) -> bool:
        try:
            mech.check_limits(mech.inverse(qq, vv), None, source="plant")
        except (LimitError, SingularityError):
            return True
        return False

    def bad_upto(k: int) -> bool:
        qq = np.ascontiguousarray(Q[:, : k + 1].transpose(1, 0, 2)).reshape(-1, nq)
        vv = np.ascontiguousarray(QD[:, : k + 1].transpose(1, 0, 2)).reshape(-1, nq)
        return bad(qq, vv)

    if hasattr(mech, "screen_limits"):
        maybe = mech.screen_limits(Q[:, : k_end + 1]).any(axis=0)
        for k in np.flatnonzero(maybe):
            if bad(Q[:, k], QD[:, k]):
                return int(k)
        return None
    if not bad_upto(k_end):
        return None
    lo, hi = 0, k_end
    while lo < hi:
        mid = (lo + hi) // 2
        if bad_upto(mid):
            hi = mid
        else:
            lo = mid + 1
    return lo


def simulate_compiled(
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
    """Closed-loop simulation of several controllers on one plant in one compiled loop.

    The same contract and results as :func:`pkmdyn.sim.simulate` (to round-off: the tests
    compare q, qd and tau to 1e-9 relative).

    Parameters
    ----------
    plant : Plant
    controllers : sequence of FeedforwardPD, sampled at the trajectory's instants.
    traj : Trajectory
        Desired motion; uniform sampling, its step is the control period [s]. The plant starts
        on the trajectory's state at t[0].
    wrench_ext : (6,), optional
        Constant process load on the plant's load body at its origin, base frame [N, N·m].
    dt_plant : float
        Largest plant step [s] (default 1e-4 s, 10 kHz); the control period is split evenly.
    method : {"euler", "heun", "verlet", "rk4"}
        Plant integrator.
    friction_rtol : float
        Relative and absolute tolerance of the plant's friction fixed point on qdd.
    progress : callable(k, K), optional
        Called after each block of control periods (the loop then runs in about 100 blocks).

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        As :func:`pkmdyn.sim.simulate`; also numba missing, a plant that is not plain, a
        mechanism without a compiled closed loop, or a controller other than FeedforwardPD
        (use backend='numpy').
    LimitError, SingularityError, ConvergenceError
        As :func:`pkmdyn.sim.simulate` (the first control instant, the same message).
    """
    from ..dynamics.solver import KINEMATICS

    if not plant.plain:
        raise InputError(
            "backend 'numba' simulates a plain plant only (no LuGre law, drift, delay or "
            "force limits): use backend 'numpy'"
        )
    if not HAVE_NUMBA:
        raise InputError(
            "backend 'numba' needs numba (pip install 'numba>=0.59'); use backend='numpy'"
        )
    if method not in INTEGRATORS:
        raise InputError(f"unknown integrator '{method}' (known: {', '.join(INTEGRATORS)})")
    t, dt = check_loop(controllers, traj, dt_plant)
    model = plant.model
    if model.forces:
        raise InputError(
            f"model '{model.name}' has force elements: force elements run on backend='numpy'"
        )
    if model.mechanism not in KINEMATICS:
        raise InputError(
            f"mechanism '{model.mechanism}' has no compiled kinematics (the compiled "
            f"simulation serves {', '.join(repr(m) for m in KINEMATICS)}); use "
            "backend='numpy'"
        )
    sub_n = int(np.ceil(dt[0] / dt_plant - 1e-9))
    h = dt[0] / sub_n
    mech = mechanism_for(model)
    from ..solver import compiled
    from ..solver.compiled import forward as cf

    C, K = len(controllers), t.size
    nq, na = mech.nq, model.topology.n_act
    tau_ff, JinvT, q_d, qd_d, kp, kv = _controller_arrays(controllers, K, nq, na)
    opts = SolverOptions(rtol=friction_rtol, atol_qdd=friction_rtol)
    friction = plant.laws is not None
    low = compiled.lower(model, opts, plant.laws if friction else None)
    extra = cf.forward_arrays(low, opts, keep=True)  # Newton's factorisation step to step
    ws = cf.forward_workspace_size(low.dims)
    kind, params = KINEMATICS[model.mechanism]
    geo, idx = params(mech)
    kind = np.int64(kind)
    has_ext = wrench_ext is not None
    we = np.zeros(6) if not has_ext else np.ascontiguousarray(wrench_ext, dtype=float)
    if we.shape != (6,) or not np.isfinite(we).all():
        raise InputError(f"wrench_ext must be 6 finite values, got {np.shape(wrench_ext)}")
    rng = np.random.default_rng(plant.seed)
    has_noise = plant.noise > 0
    noise = (
        np.stack([rng.normal(0.0, plant.noise, (C, nq)) for _ in range(K)])
        if has_noise
        else np.zeros((1, 1, 1))
    )
    qs = np.ascontiguousarray(np.repeat(np.asarray(traj.q[:1], float), C, axis=0))
    qds = np.ascontiguousarray(np.repeat(np.asarray(traj.qd[:1], float), C, axis=0))
    ss = np.zeros((C, low.nf))
    Q = np.zeros((C, K, nq))
    QD = np.zeros((C, K, nq))
    TAU = np.zeros((C, K, na))
    stat = np.zeros((C, 3), dtype=np.int64)
    stat[:, 0] = -1
    run = _run_compiled
    block = K if progress is None else max(1, -(-K // 100))
    for k0 in range(0, K, block):
        k1 = min(K, k0 + block)
        run(
            *low.args(), *extra, kind, geo, idx, k0, k1, qs, qds, ss, tau_ff, JinvT, q_d, qd_d, kp,
            kv, noise, has_noise, float(plant.quantisation), we, has_ext, friction,
            METHOD_CODES[method], sub_n, h, Q, QD, TAU, stat, ws,
        )  # fmt: skip
        if (stat[:, 1] != 0).any():
            break
        if progress is not None:
            progress(min(k1, K - 1), K)
    failed = stat[:, 1] != 0
    k_end = int(stat[failed, 0].min()) if failed.any() else K - 1
    # limits at the control instants up to the failure, as the numpy path checks them first
    k_bad = _first_bad_instant(mech, Q, QD, k_end)
    names = [c.name for c in controllers]
    if k_bad is not None:
        check_state(mech, Q[:, k_bad], QD[:, k_bad], t[k_bad], names)
    if failed.any():
        c = int(np.flatnonzero(failed & (stat[:, 0] == k_end))[0])
        code = int(stat[c, 1])
        tk = t[k_end]
        if code == ST_DIVERGED:
            raise InputError(f"simulation diverged at t = {t[k_end + 1]:.6g} s (non-finite state)")
        if code >= 10:
            from ..mechanisms.generic.kernel import STATUS

            raise (SingularityError if code == 12 else ConvergenceError)(
                f"simulation stopped in the control period from t = {tk:.6g} s: the plant's "
                f"loop-closure kinematics under controller '{names[c]}': "
                f"{STATUS.get(code - 10, code)}"
            )
        if code == ST_NOT_CONVERGED:
            raise ConvergenceError(
                f"simulation stopped in the control period from t = {tk:.6g} s: the plant's "
                f"friction iteration under controller '{names[c]}' did not converge after "
                f"{opts.max_iter} iterations (tolerance {friction_rtol:g})"
            )
        raise SingularityError(
            f"simulation stopped in the control period from t = {tk:.6g} s: the plant's "
            f"reaction system under controller '{names[c]}' is singular"
        )
    return SimulationResult(
        t=t,
        names=tuple(names),
        q_d=traj.q,
        q=Q,
        qd=QD,
        tau=TAU,
        method=method,
        dt_plant=h,
        plant_iterations=int(stat[:, 2].max()),
        coordinates=mech.coordinates,
        coordinate_units=mech.coordinate_units,
    )
