"""The numpy reference implementation of the dynamics (re-exported by :mod:`pkmdyn.dynamics`).

* :func:`inverse_dynamics` — actuator forces and every reaction along a trajectory, with the
  load-dependent friction iterated (docs/model.md §6).
* :func:`joint_space` — M(q), the bias h(q, qd) = C(q, qd) qd, g(q) and the Jacobians, built
  from the same bodies (no second hand-made model): M = sum_b J_b^T diag(m_b, I_b) J_b.
* :func:`forward_dynamics` — qdd and every reaction from the actuator forces, with friction.

The compiled :class:`~pkmdyn.dynamics.Solver` (:mod:`pkmdyn.dynamics.solver`) uses this module
for its ``"numpy"`` backend and its numpy-kinematics path; this module imports nothing of it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .._checks import finite_rows, flag, real_array
from ..errors import InputError, ModelError, PkmdynError, SingularityError
from ..mechanisms import BodyMotion, mechanism_for
from ..solver import (
    ForwardResult,
    LawBank,
    ReactionResult,
    SolverOptions,
    concatenate,
    geometry,
    solve_forward,
    solve_reactions,
)
from ..solver.forces import element_wrenches
from ..solver.reactions import _check_times, _check_wrench
from ..spatial import cross

__all__ = [
    "JointSpace",
    "body_jacobians",
    "forward_dynamics",
    "generalised_friction",
    "inverse_dynamics",
    "joint_space",
    "singular_mass_matrix",
]


def _states(mech, named: dict) -> list[np.ndarray]:
    """Check state arrays (N, nq) of one length N >= 1; InputError names the argument."""
    out = []
    for name, x in named.items():
        a = real_array(x, name, f"(N, {mech.nq})")
        if a.ndim == 1:
            a = a[None, :]
        if a.ndim != 2 or a.shape[1] != mech.nq:
            raise InputError(
                f"{name} must have shape (N, {mech.nq}) for mechanism '{mech.name}' "
                f"({', '.join(mech.coordinates)}), got {np.shape(x)}"
            )
        if a.shape[0] == 0:
            raise InputError(f"{name}: no samples (N = 0)")
        finite_rows(a, name)
        if out and a.shape[0] != out[0].shape[0]:
            raise InputError(
                f"{name} has {a.shape[0]} samples, {next(iter(named))} has {out[0].shape[0]}"
            )
        out.append(a)
    return out


def _wrench_arg(wrench_ext, N: int, name: str = "wrench_ext"):
    """The external wrench as (6,) or (N, 6) floats [N, N·m]
    (:func:`pkmdyn.solver.reactions._check_wrench`: InputError naming ``name``)."""
    return _check_wrench(wrench_ext, N, name)


def _check_tau_rows(tau, N: int, na: int):
    """Actuator forces (na,) (one row for all samples) or (N, na), finite [N]; InputError
    naming ``tau`` otherwise (a row count that differs from N names both)."""
    tau = real_array(tau, "tau", f"({na},) or (N, {na}) [N]")
    if tau.ndim == 2 and tau.shape[1] == na and tau.shape[0] != N:
        raise InputError(
            f"tau has {tau.shape[0]} rows but q has {N} samples: give one row per sample or "
            f"one ({na},) row for all"
        )
    if tau.shape not in ((na,), (N, na)):
        raise InputError(f"tau must have shape ({na},) or ({N}, {na}), got {tau.shape}")
    bad = ~np.isfinite(tau.reshape(-1, na)).all(axis=1)
    if bad.any():
        k = int(np.argmax(bad))
        at = "" if tau.ndim == 1 else f", sample {k}"
        raise InputError(f"tau{at}: values must be finite, got {tau.reshape(-1, na)[k].tolist()}")
    return tau


def inverse_dynamics(
    model,
    q,
    qd,
    qdd,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws: dict | LawBank | None = None,
    options: SolverOptions | None = None,
    keep_history: bool = False,
    t=None,
    chunk: int = 256,
) -> ReactionResult:
    """Actuator forces and every joint's reaction at (q, qd, qdd), N samples.

    Parameters
    ----------
    model : Model
    q, qd, qdd : array_like (N, nq)
        Generalised coordinates and derivatives (units of the mechanism's coordinates, e.g.
        [rad, rad, m] for the 3-UPS/UP; per s; per s²); real numbers of any precision or
        layout (converted to float64), a (nq,) row is one sample.
    wrench_ext : ndarray (N, 6) or (6,), optional
        External wrench on the load body at its origin, base frame [N, N·m].
    friction : bool
        Iterate the load-dependent friction (False: one frictionless solve).
    laws : dict joint -> FrictionLaw, or LawBank, optional
        Friction laws (default: the model's).
    options : SolverOptions, optional
        Method and tolerances.
    keep_history : bool
        Keep every iteration (then one block of samples).
    t : ndarray (N,), optional
        Sample times [s] for messages.
    chunk : int
        Samples per block (kinematics and reactions).
    """
    mech = mechanism_for(model)
    q, qd, qdd = _states(mech, {"q": q, "qd": qd, "qdd": qdd})
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
        raise InputError(f"chunk must be an integer >= 1, got {chunk!r}")
    N = q.shape[0]
    t = _check_times(t, N)
    friction = flag(friction, "friction")
    we = _wrench_arg(wrench_ext, N)
    # blocks of samples that stay in cache, kinematics included, are measurably faster; with
    # keep_history one block, so that every iteration is kept for every sample
    step = N if (keep_history or N <= chunk) else chunk
    parts = []
    for a in range(0, N, step):
        b = min(a + step, N)
        kin = mech.inverse(q[a:b], qd[a:b], qdd[a:b])
        parts.append(
            solve_reactions(
                model,
                kin.bodies,
                wrench_ext=we[a:b] if (we is not None and we.ndim == 2) else we,
                friction=friction,
                laws=laws,
                options=options,
                keep_history=keep_history,
                t=None if t is None else t[a:b],
                sample_offset=a,
            )
        )
    return parts[0] if len(parts) == 1 else concatenate(parts)


def _stack_unit_velocities(q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    N, n = q.shape
    qs = np.repeat(q, n, axis=0)
    qds = np.tile(np.eye(n), (N, 1))
    return qs, qds


def body_jacobians(model, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Velocity Jacobians of every body, from the kinematics at unit generalised velocities.

    Returns
    -------
    Jcom : ndarray (N, nb, 6, nq)
        qd -> (COM velocity [m/s], angular velocity [rad/s]), base frame.
    Jorg : ndarray (N, nb, 6, nq)
        qd -> (frame-origin velocity, angular velocity).
    """
    mech = mechanism_for(model)
    N, n = q.shape
    qs, qds = _stack_unit_velocities(q)
    bm = mech.inverse(qs, qds, np.zeros_like(qs)).bodies
    Jcom = _com_jacobian(model, bm, N, n)
    nb = Jcom.shape[1]
    Jorg = np.empty((N, nb, 6, n))
    Jorg[:, :, :3] = bm.v.reshape(N, n, nb, 3).transpose(0, 2, 3, 1)
    Jorg[:, :, 3:] = Jcom[:, :, 3:]
    return Jcom, Jorg


def _com_jacobian(model, bm: BodyMotion, N: int, n: int) -> np.ndarray:
    """(N, nb, 6, n) COM Jacobians from body motions at the n unit velocities of N samples."""
    com_local = np.array([b.com for b in model.bodies])
    rho = np.einsum("nbij,bj->nbi", bm.R, com_local)
    vcom = bm.v + cross(bm.w, rho)
    nb = vcom.shape[1]
    Jcom = np.empty((N, nb, 6, n))
    Jcom[:, :, :3] = vcom.reshape(N, n, nb, 3).transpose(0, 2, 3, 1)
    Jcom[:, :, 3:] = bm.w.reshape(N, n, nb, 3).transpose(0, 2, 3, 1)
    return Jcom


@dataclass(frozen=True)
class JointSpace:
    """Dynamics in the generalised coordinates: M qdd + h + g = J^T tau + Q_ext + Q_f.

    Attributes
    ----------
    M : (N, nq, nq) mass matrix [kg, kg·m, kg·m²].
    h : (N, nq) bias C(q, qd) qd (centrifugal, Coriolis) [N, N·m].
    g : (N, nq) gravity term [N, N·m].
    Q_ext : (N, nq) generalised external force of the wrench on the load body and of the
        model's force elements (springs, dampers, joint forces) [N, N·m].
    J : (N, na, nq) actuator Jacobian dl/dq.
    Jcom : (N, nb, 6, nq) body COM Jacobians.
    """

    M: np.ndarray
    h: np.ndarray
    g: np.ndarray
    Q_ext: np.ndarray
    J: np.ndarray
    Jcom: np.ndarray
    Jorg: np.ndarray
    bias: BodyMotion


def _mass_matrix(model, Jcom, R):
    """Body masses (nb,), base-frame inertias (N, nb, 3, 3) and M (N, nq, nq) from the COM
    Jacobians (N, nb, 6, nq) and body rotations (N, nb, 3, 3)."""
    mass = np.array([b.mass for b in model.bodies])
    I = np.einsum("nbij,bjk,nblk->nbil", R, np.array([b.inertia for b in model.bodies]), R)
    Jv, Jw = Jcom[:, :, :3], Jcom[:, :, 3:]
    M = np.einsum("b,nbik,nbil->nkl", mass, Jv, Jv) + np.einsum("nbik,nbij,nbjl->nkl", Jw, I, Jw)
    return mass, I, M


def joint_space(model, q, qd, *, wrench_ext=None, t=None) -> JointSpace:
    """M(q), h(q, qd), g(q), Q_ext and J = dl/dq from the model's bodies, N samples.

    ``q``, ``qd`` (N, nq) (a (nq,) row is one sample) are checked as by
    :func:`inverse_dynamics`; ``t`` (N,) [s] are the sample times, for force elements read
    from a file.
    """
    mech = mechanism_for(model)
    q, qd = _states(mech, {"q": q, "qd": qd})
    wrench_ext = _wrench_arg(wrench_ext, q.shape[0])
    t = _check_times(t, q.shape[0])
    Jcom, Jorg = body_jacobians(model, q)
    kin0 = mech.inverse(q, qd, np.zeros_like(q))
    bm = kin0.bodies
    mass, I, M = _mass_matrix(model, Jcom, bm.R)
    com_local = np.array([b.com for b in model.bodies])
    rho = np.einsum("nbij,bj->nbi", bm.R, com_local)
    a_bias = bm.a + cross(bm.wd, rho) + cross(bm.w, cross(bm.w, rho))
    Jv, Jw = Jcom[:, :, :3], Jcom[:, :, 3:]
    gyro = np.einsum("nbij,nbj->nbi", I, bm.wd) + cross(bm.w, np.einsum("nbij,nbj->nbi", I, bm.w))
    h = np.einsum("b,nbik,nbi->nk", mass, Jv, a_bias) + np.einsum("nbik,nbi->nk", Jw, gyro)
    g = -np.einsum("b,nbik,i->nk", mass, Jv, np.asarray(model.gravity))
    Q_ext = np.zeros_like(h)
    if wrench_ext is not None:
        k = model.body_index(model.load_body)
        we = np.broadcast_to(np.asarray(wrench_ext, float), (q.shape[0], 6))
        Q_ext = np.einsum("nik,ni->nk", Jorg[:, k], we)
    if model.forces:
        We, _ = element_wrenches(model, bm, t)
        Q_ext = Q_ext + np.einsum("nbik,nbi->nk", Jorg, We)
    return JointSpace(M=M, h=h, g=g, Q_ext=Q_ext, J=mech.jacobian(q), Jcom=Jcom, Jorg=Jorg, bias=bm)


#: M(q) counts as singular when its smallest eigenvalue is below this fraction of its largest
MASS_RTOL = 1e-12


def singular_mass_matrix(model, q, *, block: int = 4096) -> tuple[int, str] | None:
    """The first sample at which the generalised mass matrix M(q) is singular, and why.

    Forward dynamics and simulation need M(q) (:func:`joint_space`) positive definite: every
    coordinate must move some mass or inertia. A model whose moving bodies are massless (or
    whose only mass is point masses on an axis it turns about) has none; its inverse dynamics
    (statics) are fine, its forward dynamics are not.

    Parameters
    ----------
    model : Model
    q : ndarray (N, nq)
        Poses in the mechanism's units.

    Returns
    -------
    (k, message) or None
        The sample index and a one-line reason naming the massless bodies and the field to
        set, or None when M is positive definite at every sample (smallest eigenvalue above
        ``MASS_RTOL`` times the largest).
    """
    mech = mechanism_for(model)
    (q,) = _states(mech, {"q": q})
    for a in range(0, q.shape[0], block):
        qa = q[a : a + block]
        Jcom, _ = body_jacobians(model, qa)
        R = mech.inverse(qa, np.zeros_like(qa), np.zeros_like(qa)).bodies.R
        M = _mass_matrix(model, Jcom, R)[2]
        ev = np.linalg.eigvalsh(M)  # (n, nq), ascending
        bad = ev[:, 0] <= MASS_RTOL * np.maximum(ev[:, -1], 0.0)
        if not bad.any():
            continue
        k = int(np.argmax(bad))
        massless = [f"{i}({b.name})" for i, b in enumerate(model.bodies) if b.mass <= 0.0]
        which = (
            f"bodies of zero mass: {', '.join(massless)} (field 'bodies[i].mass' or their "
            "parts' 'mass')"
            if massless
            else "check the bodies' inertias (field 'bodies[i].inertia' or their parts)"
        )
        return a + k, (
            f"the mass matrix M(q) is singular (eigenvalues {ev[k, 0]:.3g} to {ev[k, -1]:.3g}): "
            f"some coordinate moves no mass or inertia; {which}; forward dynamics and "
            "simulation need mass on every moving direction"
        )
    return None


def _raise_if_massless(model, q, where: str, k0: int = 0) -> None:
    """ModelError naming the sample when M(q) is singular there (else nothing).

    Called while another error is being raised: a failure of this check itself (a pose whose
    kinematics fail, a non-finite M) is not reported, so that the original error stands.
    ``k0`` is the sample index of ``q[0]``.
    """
    try:
        with np.errstate(all="ignore"):  # the pose may be the singular one that failed
            found = singular_mass_matrix(model, q)
    except (PkmdynError, ArithmeticError, np.linalg.LinAlgError, ValueError):
        return
    if found is not None:
        k, why = found
        raise ModelError(f"{model.source}: {where} at sample {k0 + k}: {why}")


def generalised_friction(model, q, friction_wrench) -> np.ndarray:
    """Generalised friction force Q_f (N, nq) [N, N·m per unit of q] of the joints' friction.

    Q_f = sum_j J_rel,j^T f_j with f_j the friction wrench of joint j at its centre (on the child,
    its reaction on the parent) and J_rel,j the map from qd to the joint's relative twist there;
    so Q_f . qd is the total friction power and M qdd + h + g = J^T tau + Q_ext + Q_f.

    Parameters
    ----------
    q : ndarray (N, nq)
    model : Model
    q : ndarray (N, nq)
        Poses.
    friction_wrench : ndarray (N, nj, 6)
        ``ReactionResult.friction`` [N, N·m], base frame.
    """
    mech = mechanism_for(model)
    q = np.atleast_2d(np.asarray(q, float))
    N, n = q.shape
    qs, qds = _stack_unit_velocities(q)
    geo = geometry(model, mech.inverse(qs, qds).bodies)
    nj = geo.w_rel.shape[1]
    v = geo.v_rel.reshape(N, n, nj, 3)
    w = geo.w_rel.reshape(N, n, nj, 3)
    f = np.asarray(friction_wrench)
    return np.einsum("nji,nkji->nk", f[:, :, :3], v) + np.einsum("nji,nkji->nk", f[:, :, 3:], w)


def forward_dynamics(
    model,
    q,
    qd,
    tau,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws: dict | LawBank | None = None,
    options: SolverOptions | None = None,
    t=None,
    s_init=None,
) -> ForwardResult:
    """Generalised accelerations and every reaction from the actuator forces, N samples.

    Parameters
    ----------
    model : Model
    q, qd : array_like (N, nq)
        State (units of the mechanism's coordinates, per s); a (nq,) row is one sample.
    tau : ndarray (N, na) or (na,)
        Actuator forces [N].
    wrench_ext : ndarray (N, 6) or (6,), optional
        External wrench on the load body at its origin, base frame [N, N·m].
    friction : bool
        Include the load-dependent friction.
    laws : dict joint -> FrictionLaw, or LawBank, optional
        Friction laws (e.g. a plant's "true" laws with a regularised sign); default the model's.
    options : SolverOptions, optional
        Method and tolerances (``rtol``, ``atol_qdd``, ``newton``).
    t : ndarray (N,), optional
        Sample times [s] for messages.
    s_init : ndarray (N, nf), optional
        Friction scalars to start from (``reactions.scalars`` of a nearby solve).

    Returns
    -------
    ForwardResult
        ``qdd`` (N, nq) and ``reactions`` (ReactionResult).

    Raises
    ------
    InputError
        Bad arguments (named).
    SingularityError, ConvergenceError
        A singular reaction system, or a friction iteration that does not converge (names the
        sample).
    ModelError
        The mass matrix is singular there: a model without mass on some direction (names the
        bodies and the field).
    """
    mech = mechanism_for(model)
    q, qd = _states(mech, {"q": q, "qd": qd})
    N, n = q.shape
    tau = _check_tau_rows(tau, N, mech.na)
    wrench_ext = _wrench_arg(wrench_ext, N)
    t = _check_times(t, N)
    friction = flag(friction, "friction")
    if s_init is not None:
        s_init = real_array(s_init, "s_init", "(N, nf)")
    # one kinematics call: the actual state (qdd = 0) and the n unit velocities per sample
    qs, qds = _stack_unit_velocities(q)
    kin = mech.inverse(np.vstack([q, qs]), np.vstack([qd, qds]), np.zeros((N * (n + 1), n)))
    bm = kin.bodies
    bias = BodyMotion(*(getattr(bm, f)[:N] for f in ("R", "r", "v", "a", "w", "wd")))
    Jcom = _com_jacobian(
        model, BodyMotion(*(getattr(bm, f)[N:] for f in ("R", "r", "v", "a", "w", "wd"))), N, n
    )
    try:
        res = solve_forward(
            model,
            bias,
            Jcom,
            tau,
            wrench_ext=wrench_ext,
            friction=friction,
            laws=laws,
            options=options,
            t=t,
            s_init=s_init,
        )
    except SingularityError:  # say why when it is the model's mass, not the pose
        _raise_if_massless(model, q, "forward dynamics")
        raise
    return dataclasses.replace(
        res, coordinates=tuple(mech.coordinates), coordinate_units=tuple(mech.coordinate_units)
    )
