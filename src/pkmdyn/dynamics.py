"""Inverse and forward dynamics of a mechanism from its kinematics and the reaction solver.

* :func:`inverse_dynamics` — actuator forces and every reaction along a trajectory, with the
  load-dependent friction iterated (SPEC §4).
* :func:`joint_space` — M(q), the bias h(q, qd) = C(q, qd) qd, g(q) and the Jacobians, built
  from the same bodies (no second hand-made model): M = sum_b J_b^T diag(m_b, I_b) J_b.
* :func:`forward_dynamics` — qdd and every reaction from the actuator forces, with friction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kinematics import BodyMotion, cross, mechanism_for
from .reactions import ReactionResult, concatenate, solve_forward, solve_reactions
from .tree import geometry

__all__ = [
    "JointSpace",
    "body_jacobians",
    "forward_dynamics",
    "generalised_friction",
    "inverse_dynamics",
    "joint_space",
]


def inverse_dynamics(
    model,
    q,
    qd,
    qdd,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws=None,
    keep_history: bool = False,
    t=None,
    method: str = "tree",
    rtol: float = 1e-12,
    atol: float = 1e-9,
    engineering_tol: float = 1.0,
    max_iter: int = 100,
    eps: float = 1e-9,
    chunk: int = 256,
) -> ReactionResult:
    """Actuator forces and every joint's reaction at (q, qd, qdd), N samples.

    Parameters
    ----------
    q, qd, qdd : ndarray (N, 3)
        Generalised coordinates and derivatives [rad, rad, m; per s; per s²].
    wrench_ext : ndarray (N, 6) or (6,), optional
        External wrench on the load body at its origin, base frame [N, N·m].
    friction, laws, keep_history, t, method, rtol, atol, engineering_tol, max_iter, eps :
        see :func:`pkmdyn.reactions.solve_reactions`.
    chunk : int
        Samples per block (kinematics and reactions); one block with ``keep_history``.
    """
    mech = mechanism_for(model)
    q, qd, qdd = (np.atleast_2d(np.asarray(x, float)) for x in (q, qd, qdd))
    N = q.shape[0]
    we = None if wrench_ext is None else np.asarray(wrench_ext, float)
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
                keep_history=keep_history,
                t=None if t is None else t[a:b],
                method=method,
                rtol=rtol,
                atol=atol,
                engineering_tol=engineering_tol,
                max_iter=max_iter,
                eps=eps,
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
    Q_ext : (N, nq) generalised external force of the wrench on the load body.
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


def joint_space(model, q, qd, *, wrench_ext=None) -> JointSpace:
    """M(q), h(q, qd), g(q), Q_ext and J = dl/dq from the model's bodies, N samples."""
    mech = mechanism_for(model)
    q = np.atleast_2d(np.asarray(q, float))
    qd = np.atleast_2d(np.asarray(qd, float))
    Jcom, Jorg = body_jacobians(model, q)
    kin0 = mech.inverse(q, qd, np.zeros_like(q))
    bm = kin0.bodies
    mass = np.array([b.mass for b in model.bodies])
    I = np.einsum("nbij,bjk,nblk->nbil", bm.R, np.array([b.inertia for b in model.bodies]), bm.R)
    com_local = np.array([b.com for b in model.bodies])
    rho = np.einsum("nbij,bj->nbi", bm.R, com_local)
    a_bias = bm.a + cross(bm.wd, rho) + cross(bm.w, cross(bm.w, rho))
    Jv, Jw = Jcom[:, :, :3], Jcom[:, :, 3:]
    M = np.einsum("b,nbik,nbil->nkl", mass, Jv, Jv) + np.einsum("nbik,nbij,nbjl->nkl", Jw, I, Jw)
    gyro = np.einsum("nbij,nbj->nbi", I, bm.wd) + cross(bm.w, np.einsum("nbij,nbj->nbi", I, bm.w))
    h = np.einsum("b,nbik,nbi->nk", mass, Jv, a_bias) + np.einsum("nbik,nbi->nk", Jw, gyro)
    g = -np.einsum("b,nbik,i->nk", mass, Jv, np.asarray(model.gravity))
    Q_ext = np.zeros_like(h)
    if wrench_ext is not None:
        k = model.body_index(model.load_body)
        we = np.broadcast_to(np.asarray(wrench_ext, float), (q.shape[0], 6))
        Q_ext = np.einsum("nik,ni->nk", Jorg[:, k], we)
    return JointSpace(M=M, h=h, g=g, Q_ext=Q_ext, J=mech.jacobian(q), Jcom=Jcom, Jorg=Jorg, bias=bm)


def generalised_friction(model, q, friction_wrench) -> np.ndarray:
    """Generalised friction force Q_f (N, nq) [N, N·m per unit of q] of the joints' friction.

    Q_f = sum_j J_rel,j^T f_j with f_j the friction wrench of joint j at its centre (on the child,
    its reaction on the parent) and J_rel,j the map from qd to the joint's relative twist there;
    so Q_f . qd is the total friction power and M qdd + h + g = J^T tau + Q_ext + Q_f.

    Parameters
    ----------
    q : ndarray (N, nq)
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
    laws=None,
    t=None,
    method: str = "tree",
    rtol: float = 1e-12,
    atol: float = 1e-12,
    max_iter: int = 100,
    eps: float = 1e-9,
    s_init=None,
    newton: bool = True,
):
    """Generalised accelerations (N, nq) and every reaction from the actuator forces.

    Parameters
    ----------
    q, qd : ndarray (N, 3)
    tau : ndarray (N, 3) actuator forces [N].
    laws : dict, optional
        Friction laws (e.g. the plant's "true" laws with a regularised sign); default the model's.
    t, method, rtol, atol, max_iter, eps, s_init, newton :
        see :func:`pkmdyn.reactions.solve_forward`.

    Returns
    -------
    qdd : ndarray (N, 3); result : ReactionResult
    """
    mech = mechanism_for(model)
    q = np.atleast_2d(np.asarray(q, float))
    qd = np.atleast_2d(np.asarray(qd, float))
    N, n = q.shape
    # one kinematics call: the actual state (qdd = 0) and the n unit velocities per sample
    qs, qds = _stack_unit_velocities(q)
    kin = mech.inverse(np.vstack([q, qs]), np.vstack([qd, qds]), np.zeros((N * (n + 1), n)))
    bm = kin.bodies
    bias = BodyMotion(*(getattr(bm, f)[:N] for f in ("R", "r", "v", "a", "w", "wd")))
    Jcom = _com_jacobian(
        model, BodyMotion(*(getattr(bm, f)[N:] for f in ("R", "r", "v", "a", "w", "wd"))), N, n
    )
    return solve_forward(
        model,
        bias,
        Jcom,
        tau,
        wrench_ext=wrench_ext,
        friction=friction,
        laws=laws,
        t=t,
        method=method,
        rtol=rtol,
        atol=atol,
        max_iter=max_iter,
        eps=eps,
        s_init=s_init,
        newton=newton,
    )
