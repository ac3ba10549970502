"""Every joint's reaction wrench and the actuator forces, by free-body equilibrium of each member.

The solver is generic: it knows joint types (universal, prismatic, spherical, weld, revolute),
bodies and loads, never a particular mechanism. For each moving body b it writes the six
Newton-Euler equations about the body's COM (base-frame components)::

    sum_{j: child(j)=b} T(c_j - c_b) W_j - sum_{j: parent(j)=b} T(c_j - c_b) W_j
        = [m a_c; I wd + w x I w] - [m g; 0] - W_ext,b

with W_j = C_j lambda_j + a_j tau_j + f_j the whole wrench that joint j's parent exerts on its
child at the joint centre c_j: constraint reaction (basis C_j), actuator force tau_j along the axis
(actuated prismatic joints) and friction f_j. T(d) = [[I, 0], [d x, I]] moves a wrench.

Two ways to the one solution, both batched over samples: ``method="full"`` assembles these
6 nb equations (the paper's disassembly method, 54 x 54 for LOMP) and solves them by LU;
``method="tree"`` (default, :mod:`pkmdyn.tree`) eliminates them along a spanning tree. The
friction is then iterated with the reactions (SPEC §4).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import ConvergenceError, SingularityError
from .friction import FrictionLaw, laws_from_model, screw_torque
from .kinematics import BodyMotion, cross, dot
from .model import JOINT_CONSTRAINTS
from .tree import TreeLinear, geometry, tree

__all__ = [
    "Layout",
    "ReactionResult",
    "body_wrenches",
    "concatenate",
    "equilibrium_residual",
    "joint_frames",
    "layout",
    "solve_forward",
    "solve_reactions",
]


def _perp_pair(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing ``axis`` to a right-handed orthonormal triad."""
    h = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(axis, h)
    t1 /= np.linalg.norm(t1)
    return t1, np.cross(axis, t1)


@dataclass(frozen=True)
class _JointSlot:
    index: int
    name: str
    type: str
    parent: int  # -1 = ground
    child: int
    col: int  # first unknown column
    ncol: int  # constraint unknowns (+1 if actuated)
    actuator: int  # actuator index or -1
    perp: tuple | None  # (t1, t2) perpendicular to axis, in the parent frame
    nfric: int  # friction scalars
    fcol: int  # first friction scalar


@dataclass(frozen=True)
class Layout:
    """Unknown and equation layout of a model, built once (see :func:`layout`)."""

    slots: tuple[_JointSlot, ...]
    n_unknowns: int
    n_equations: int
    actuators: tuple[str, ...]
    n_friction: int


def layout(model) -> Layout:
    """The unknown layout: joint by joint (model order) its constraint unknowns, then the
    actuator force of an actuated joint. Cached with the frozen model."""
    cache = model._index
    if "layout" in cache:
        return cache["layout"]
    slots = []
    col = 0
    fcol = 0
    act = []
    for k, j in enumerate(model.joints):
        ncol = JOINT_CONSTRAINTS[j.type] + (1 if j.actuated else 0)
        perp = _perp_pair(np.asarray(j.axis)) if j.type in ("prismatic", "revolute") else None
        nfric = 0
        if j.friction is not None:
            nfric = {
                "universal": 2,
                "prismatic": 1,
                "revolute": 1,
                "weld": 0,
                "spherical": 3 if j.friction.mode == "per_axis" else 1,
            }[j.type]
        slots.append(
            _JointSlot(
                k,
                j.name,
                j.type,
                model.body_index(j.parent),
                model.body_index(j.child),
                col,
                ncol,
                len(act) if j.actuated else -1,
                perp,
                nfric,
                fcol,
            )
        )
        if j.actuated:
            act.append(j.name)
        col += ncol
        fcol += nfric
    neq = 6 * len(model.bodies)
    if col != neq:
        raise SingularityError(
            f"model '{model.name}': {col} reaction unknowns for {neq} body equations; the "
            "member-by-member system must be square (mechanism over- or under-constrained)"
        )
    lay = Layout(tuple(slots), col, neq, tuple(act), fcol)
    cache["layout"] = lay
    return lay


# ------------------------------------------------------------------------------------------
# Per-sample geometry
# ------------------------------------------------------------------------------------------
def _skew(d: np.ndarray) -> np.ndarray:
    S = np.zeros(d.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2] = -d[..., 2], d[..., 1]
    S[..., 1, 0], S[..., 1, 2] = d[..., 2], -d[..., 0]
    S[..., 2, 0], S[..., 2, 1] = -d[..., 1], d[..., 0]
    return S


@dataclass(frozen=True)
class JointFrames:
    """Per-sample joint geometry and relative motion (base frame), N samples, nj joints.

    Attributes
    ----------
    centre : (N, nj, 3) joint centres [m].
    basis : list of (N, 6, ncol) wrench bases (constraint columns, then the actuator column).
    w_rel : (N, nj, 3) child-minus-parent angular velocity [rad/s].
    v_rel : (N, nj, 3) child-minus-parent velocity of the points at the centre [m/s].
    axes : list of (N, 3, n) friction directions (U: u1, u2; P, R: axis; S: see mode).
    rates : list of (N, n) relative rates along those directions [rad/s or m/s].
    """

    centre: np.ndarray
    basis: list
    w_rel: np.ndarray
    v_rel: np.ndarray
    axes: list
    rates: list
    moment_dir: list  # True where the friction direction is a moment (rotation)


def joint_frames(model, motion: BodyMotion, *, eps: float = 1e-9) -> JointFrames:
    """Joint centres, wrench bases and relative rates of every joint from the body motion."""
    lay = layout(model)
    N = motion.R.shape[0]
    nj = len(model.joints)
    centre = np.zeros((N, nj, 3))
    w_rel = np.zeros((N, nj, 3))
    v_rel = np.zeros((N, nj, 3))
    basis, axes, rates, mdir = [], [], [], []
    eye = np.broadcast_to(np.eye(3), (N, 3, 3))

    def body_frame(b):
        if b < 0:
            return eye, np.zeros((N, 3)), np.zeros((N, 3)), np.zeros((N, 3))
        return motion.R[:, b], motion.r[:, b], motion.v[:, b], motion.w[:, b]

    for s, j in zip(lay.slots, model.joints, strict=True):
        Rp, rp, vp, wp = body_frame(s.parent)
        Rc, rc, vc, wc = body_frame(s.child)
        c = rp + Rp @ np.asarray(j.centre_parent)
        centre[:, s.index] = c
        wr = wc - wp
        vr = (vc + cross(wc, c - rc)) - (vp + cross(wp, c - rp))
        w_rel[:, s.index], v_rel[:, s.index] = wr, vr
        B = np.zeros((N, 6, s.ncol))
        if j.type == "universal":
            u1 = Rp @ np.asarray(j.axis1)
            u2 = Rc @ np.asarray(j.axis2)
            n = cross(u1, u2)
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            B[:, :3, :3] = eye
            B[:, 3:, 3] = n
            ax = np.stack([u1, u2], axis=2)
            rt = np.einsum("ni,nik->nk", wr, ax)
            is_m = True
        elif j.type in ("prismatic", "revolute"):
            e = Rp @ np.asarray(j.axis)
            t1, t2 = (Rp @ t for t in s.perp)
            if j.type == "prismatic":
                B[:, :3, 0], B[:, :3, 1] = t1, t2
                B[:, 3:, 2:5] = eye
                rt = dot(vr, e)[:, None]
                is_m = False
            else:
                B[:, :3, :3] = eye
                B[:, 3:, 3], B[:, 3:, 4] = t1, t2
                rt = dot(wr, e)[:, None]
                is_m = True
            if j.actuated:
                B[:, :3, -1] = e
            ax = e[:, :, None]
        elif j.type == "spherical":
            B[:, :3, :3] = eye
            is_m = True
            if j.friction is not None and j.friction.mode == "per_axis":
                ax = np.array(eye)
                rt = wr.copy()
            else:
                mag = np.linalg.norm(wr, axis=1)
                unit = np.where(
                    mag[:, None] < eps, 0.0, wr / np.where(mag < eps, 1.0, mag)[:, None]
                )
                ax = unit[:, :, None]
                rt = mag[:, None]
        else:  # weld
            B[:, :, :] = np.eye(6)
            ax = np.zeros((N, 3, 0))
            rt = np.zeros((N, 0))
            is_m = True
        basis.append(B)
        axes.append(ax)
        rates.append(rt)
        mdir.append(is_m)
    return JointFrames(centre, basis, w_rel, v_rel, axes, rates, mdir)


def body_wrenches(model, motion: BodyMotion, wrench_ext=None):
    """COM positions and the right-hand side inertial - applied of every body.

    Parameters
    ----------
    wrench_ext : ndarray (N, 6) or (6,), optional
        External wrench on ``model.load_body`` at its frame origin, base frame [N, N·m].

    Returns
    -------
    com : (N, nb, 3) [m]; inertial : (N, nb, 6) [N, N·m] (m a_c; I wd + w x I w about the COM);
    applied : (N, nb, 6) gravity plus external, about the COM.
    """
    N, nb = motion.r.shape[:2]
    com_local = np.array([b.com for b in model.bodies])
    mass = np.array([b.mass for b in model.bodies])
    I_local = np.array([b.inertia for b in model.bodies])
    rho = np.einsum("nbij,bj->nbi", motion.R, com_local)
    com = motion.r + rho
    w, wd = motion.w, motion.wd
    acc = motion.a + cross(wd, rho) + cross(w, cross(w, rho))
    I = motion.R @ I_local @ np.swapaxes(motion.R, -1, -2)
    Iw = np.einsum("nbij,nbj->nbi", I, w)
    inertial = np.concatenate(
        [mass[None, :, None] * acc, np.einsum("nbij,nbj->nbi", I, wd) + cross(w, Iw)], axis=2
    )
    applied = np.zeros((N, nb, 6))
    applied[:, :, :3] = mass[None, :, None] * np.asarray(model.gravity)[None, None, :]
    if wrench_ext is not None:
        we = np.broadcast_to(np.asarray(wrench_ext, float), (N, 6))
        k = model.body_index(model.load_body)
        applied[:, k, :3] += we[:, :3]
        applied[:, k, 3:] += we[:, 3:] + cross(motion.r[:, k] - com[:, k], we[:, :3])
    return com, inertial, applied


# ------------------------------------------------------------------------------------------
# Assembly and solution
# ------------------------------------------------------------------------------------------
def _assemble(model, frames: JointFrames, com: np.ndarray):
    """A (N, neq, nx) and the friction-direction columns D (N, neq, nf)."""
    lay = layout(model)
    N = com.shape[0]
    A = np.zeros((N, lay.n_equations, lay.n_unknowns))
    D = np.zeros((N, lay.n_equations, lay.n_friction))
    for s in lay.slots:
        B = frames.basis[s.index]
        dirs = None
        if s.nfric:
            ax = frames.axes[s.index]
            dirs = np.zeros((N, 6, s.nfric))
            if frames.moment_dir[s.index]:
                dirs[:, 3:] = ax
            else:
                dirs[:, :3] = ax
        for b, sgn in ((s.child, 1.0), (s.parent, -1.0)):
            if b < 0:
                continue
            S = _skew(frames.centre[:, s.index] - com[:, b])
            rows = slice(6 * b, 6 * b + 6)
            blk = B.copy()
            blk[:, 3:] += S @ B[:, :3]
            A[:, rows, s.col : s.col + s.ncol] = sgn * blk
            if dirs is not None:
                dblk = dirs.copy()
                dblk[:, 3:] += S @ dirs[:, :3]
                D[:, rows, s.fcol : s.fcol + s.nfric] = sgn * dblk
    return A, D


def _wrench_maps(lay: Layout, frames: JointFrames, N: int):
    """Matrices mapping unknowns X and friction scalars s to the joint wrenches (N, 6 nj)."""
    nj = len(lay.slots)
    BX = np.zeros((N, 6 * nj, lay.n_unknowns))
    BS = np.zeros((N, 6 * nj, lay.n_friction))
    for sl in lay.slots:
        r = 6 * sl.index
        BX[:, r : r + 6, sl.col : sl.col + sl.ncol] = frames.basis[sl.index]
        if sl.nfric:
            off = 3 if frames.moment_dir[sl.index] else 0
            BS[:, r + off : r + off + 3, sl.fcol : sl.fcol + sl.nfric] = frames.axes[sl.index]
    return BX, BS


@dataclass(frozen=True)
class ReactionResult:
    """Actuator forces, joint reactions and friction for N samples.

    Attributes
    ----------
    tau : ndarray (N, na)
        Actuator forces [N] of ``actuators`` (P1-P3), positive pushing the platform away.
    wrench : ndarray (N, nj, 6)
        Whole wrench (force [N], moment [N·m]) that each joint's parent exerts on its child at
        the joint centre, base frame: constraint reaction + friction (+ tau along the axis for
        an actuated joint). Joint order is ``joints``.
    friction : ndarray (N, nj, 6)
        The friction part of ``wrench``.
    load : ndarray (N, nj)
        Normal load used by each joint's friction law [N] (from the previous iterate).
    friction_power : ndarray (N, nj)
        Power of each joint's friction on the mechanism [W] (<= 0).
    drive_power : ndarray (N, na)
        tau_i times the actuated joint's sliding rate [W].
    screw_torque : ndarray (N, nj)
        Ball-screw friction torque [N·m] (eq. 20a), zero for joints without a screw.
    centre : ndarray (N, nj, 3)
        Joint centres [m].
    iterations : ndarray (N,) int
        Solves until the actuator forces met the tolerance (1 = frictionless, no friction).
    iterations_engineering : ndarray (N,) int
        The same with the engineering tolerance of 1 N (the paper's "3rd iteration").
    history : tuple of (tau, wrench)
        Every iteration's actuator forces and whole wrenches (when requested); history[0] is
        the frictionless solution.
    scalars : ndarray (N, nf)
        The friction scalars of the solution (a warm start for the next solve).
    """

    tau: np.ndarray
    wrench: np.ndarray
    friction: np.ndarray
    load: np.ndarray
    friction_power: np.ndarray
    drive_power: np.ndarray
    screw_torque: np.ndarray
    centre: np.ndarray
    iterations: np.ndarray
    iterations_engineering: np.ndarray
    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    history: tuple = ()
    scalars: np.ndarray | None = None

    def joint(self, name: str) -> np.ndarray:
        """Whole wrench (N, 6) of joint ``name``."""
        return self.wrench[:, self.joints.index(name)]


def solve_reactions(
    model,
    motion: BodyMotion,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws: dict[str, FrictionLaw] | None = None,
    method: str = "tree",
    rtol: float = 1e-12,
    atol: float = 1e-9,
    engineering_tol: float = 1.0,
    max_iter: int = 100,
    eps: float = 1e-9,
    keep_history: bool = False,
    t=None,
    sample_offset: int = 0,
) -> ReactionResult:
    """Actuator forces and every joint's reaction for N samples, friction iterated to convergence.

    Parameters
    ----------
    model : Model
    motion : BodyMotion
        Every body's motion (from the mechanism's kinematics), N samples.
    wrench_ext : ndarray (N, 6) or (6,), optional
        External wrench on the model's load body at its origin, base frame [N, N·m].
    friction : bool
        False gives the frictionless solution (one solve).
    laws : dict joint name -> FrictionLaw, optional
        Friction laws; default the model's own (Coulomb + viscous, exact sign).
    method : {"tree", "full"}
        "full" assembles and solves the 6 nb member-by-member equations (the paper's
        disassembly method, 54 x 54 for LOMP); "tree" (default) solves the same equations by
        spanning-tree elimination (:mod:`pkmdyn.tree`), much faster. Both give one solution.
    rtol, atol : float
        Convergence: every sample's largest actuator-force change below atol + rtol |tau| [N].
    engineering_tol : float
        Tolerance [N] for the reported engineering iteration count.
    max_iter : int
        Most solves before :class:`ConvergenceError`.
    eps : float
        Rates below eps [rad/s, m/s] count as zero in the sign function.
    keep_history : bool
        Keep every iteration's tau and wrenches.
    t : ndarray (N,), optional
        Sample times [s], only for error messages.
    sample_offset : int
        Index of the first sample within a larger run, for error messages.

    Raises
    ------
    SingularityError
        The equilibrium system is singular at a sample.
    ConvergenceError
        The friction iteration did not converge (message names the worst sample and time).
    """
    com, inertial, applied = body_wrenches(model, motion, wrench_ext)
    geo = geometry(model, motion, eps=eps)
    lin = _linear(
        model,
        motion,
        geo,
        com,
        inertial,
        applied,
        method=method,
        t=t,
        eps=eps,
        offset=sample_offset,
    )
    result, _ = _iterate(
        model,
        geo,
        lin,
        friction=friction,
        laws=laws,
        rtol=rtol,
        atol=atol,
        engineering_tol=engineering_tol,
        max_iter=max_iter,
        eps=eps,
        keep_history=keep_history,
        t=t,
        offset=sample_offset,
    )
    return result


def concatenate(parts: list[ReactionResult]) -> ReactionResult:
    """One ReactionResult from results of consecutive blocks of samples (history dropped)."""
    first = parts[0]
    fields = {}
    for f in dataclasses.fields(ReactionResult):
        v = getattr(first, f.name)
        if isinstance(v, np.ndarray):
            fields[f.name] = np.concatenate([getattr(p, f.name) for p in parts], axis=0)
        else:
            fields[f.name] = v
    fields["history"] = ()
    return ReactionResult(**fields)


def _where(t, k, offset=0):
    """' at sample k (t = ...)' for messages; k is block-local, offset the block's start."""
    return f"sample {k + offset}" + (f" (t = {t[k]:.6g} s)" if t is not None else "")


class _FullLinear:
    """The assembled member-by-member system solved once: W(s) = W0 + Ws s, mon = m0 + ms s."""

    def __init__(self, W0, Ws, Wf, m0, ms):
        self.W0, self.Ws, self.Wf, self.m0, self.ms = W0, Ws, Wf, m0, ms

    def evaluate(self, s, *, forces_only: bool = False):
        N, nj = self.W0.shape[:2]
        if not s.size:
            W, m = self.W0, self.m0
        else:
            W = self.W0 + (self.Ws.reshape(N, nj * 6, -1) @ s[..., None]).reshape(N, nj, 6)
            m = self.m0 + (self.ms @ s[..., None])[..., 0]
        return (W[:, :, :3] if forces_only else W), m

    def friction(self, s):
        return np.einsum("njis,ns->nji", self.Wf, s)

    def force_jacobian(self):
        return self.Ws[:, :, :3]

    def force_map(self):
        return self.W0[:, :, :3], self.Ws[:, :, :3], self.m0, self.ms


def _linear(
    model, motion, geo, com, inertial, applied, *, method, t, eps, tau_known=None, K=None, offset=0
):
    """The linear part of the reaction problem for given friction scalars, by the tree
    elimination (default) or by the assembled member-by-member system."""
    if method == "tree":
        try:
            return TreeLinear(model, geo, com, inertial, applied, tau_known=tau_known, K=K)
        except SingularityError as exc:
            k = int(exc.args[0])
            raise SingularityError(f"reaction system singular at {_where(t, k, offset)}") from None
    if method != "full":
        raise ValueError(f"unknown method '{method}' (known: tree, full)")
    lay = layout(model)
    frames = joint_frames(model, motion, eps=eps)
    N = com.shape[0]
    A, D = _assemble(model, frames, com)
    rhs = (inertial - applied).reshape(N, -1)
    act = _actuator_columns(lay)
    if tau_known is not None:
        tau_known = np.broadcast_to(np.asarray(tau_known, float), (N, act.size))
        rhs = rhs - np.einsum("nik,nk->ni", A[:, :, act], tau_known)
        A = A.copy()
        A[:, :, act] = -K.reshape(N, A.shape[1], -1)
    try:
        Y = np.linalg.solve(A, np.concatenate([rhs[:, :, None], D], axis=2))
    except np.linalg.LinAlgError:
        cond = np.linalg.cond(A)
        k = int(np.argmax(~np.isfinite(cond) | (cond > 1e14)))
        raise SingularityError(f"reaction system singular at {_where(t, k, offset)}") from None
    BX, BS = _wrench_maps(lay, frames, N)
    nj = len(lay.slots)
    X0, Xs = Y[:, :, 0], -Y[:, :, 1:]
    if tau_known is not None:
        BXa = BX[:, :, act].copy()
        BX = BX.copy()
        BX[:, :, act] = 0.0
        W0 = np.einsum("nij,nj->ni", BX, X0) + np.einsum("nij,nj->ni", BXa, tau_known)
    else:
        W0 = np.einsum("nij,nj->ni", BX, X0)
    Ws = np.einsum("nij,njs->nis", BX, Xs) + BS
    return _FullLinear(
        W0.reshape(N, nj, 6),
        Ws.reshape(N, nj, 6, -1),
        BS.reshape(N, nj, 6, -1),
        X0[:, act],
        Xs[:, act],
    )


def _normal_load(model, geo, W: np.ndarray) -> np.ndarray:
    """Normal load (N, nj) [N] of every joint from its whole reaction (SPEC §4 options).

    ``W`` (N, nj, 6) or, when no joint uses ``moment_spacing``, only its forces (N, nj, 3)."""
    load = np.sqrt(np.einsum("nji,nji->nj", W[:, :, :3], W[:, :, :3]))
    for k, j in enumerate(model.joints):
        spec = j.friction
        if spec is None or j.type != "prismatic":
            continue
        e = geo.p_axis[:, k]
        if spec.load == "transverse":
            F = W[:, k, :3]
            load[:, k] = np.linalg.norm(F - dot(F, e)[:, None] * e, axis=1)
        if spec.moment_spacing:
            M = W[:, k, 3:]
            Mt = np.linalg.norm(M - dot(M, e)[:, None] * e, axis=1)
            load[:, k] += Mt / spec.moment_spacing
    return load


def _law_bank(model, laws: dict):
    """Group the friction scalars by law class and stack each law's parameters into arrays, so
    that each class is evaluated once per iteration over all its joints (laws are elementwise).
    Cached for the last laws mapping used with the model (laws are frozen objects)."""
    cached = model._index.get("law_bank")
    if cached is not None and cached[0] is laws and cached[1] == tuple(laws.items()):
        return cached[2]
    bank = _make_law_bank(model, laws)
    model._index["law_bank"] = (laws, tuple(laws.items()), bank)
    return bank


def _make_law_bank(model, laws: dict):
    tr = tree(model)
    groups: dict = {}
    for c, k in enumerate(tr.s_joint):
        name = model.joints[k].name
        if name not in laws:
            continue
        law = laws[name]
        groups.setdefault((type(law), law.v_r, law.eps), []).append((c, law, k))
    bank = []
    for (cls, _, _), items in groups.items():
        kwargs = {}
        for f in dataclasses.fields(cls):
            vals = [getattr(law, f.name) for _, law, _ in items]
            same = all(v == vals[0] for v in vals)
            kwargs[f.name] = vals[0] if (same or f.name in ("v_r", "eps")) else np.array(vals)
        bank.append(
            (np.array([c for c, _, _ in items]), cls(**kwargs), np.array([k for _, _, k in items]))
        )
    return bank


def _screw_joints(model) -> list[int]:
    return [
        k
        for k, j in enumerate(model.joints)
        if j.friction is not None and j.friction.screw_radius is not None
    ]


def _actuator_columns(lay: Layout) -> np.ndarray:
    return np.array([s.col + s.ncol - 1 for s in lay.slots if s.actuator >= 0], dtype=int)


def _iterate(
    model,
    geo,
    lin,
    *,
    friction,
    laws,
    rtol,
    atol,
    engineering_tol,
    max_iter,
    eps,
    keep_history,
    t,
    tau_known=None,
    s_init=None,
    newton=False,
    offset=0,
):
    """The friction iteration (SPEC §4) on the linear problem ``lin`` (W(s), mon(s)).

    Fixed point (paper Fig. 11): s^{k+1} = law(load(W(s^k)), rates). With ``newton`` the same
    fixed point is solved by Newton's method (the laws' load derivative by a unit secant, exact
    for laws affine in the load); it needs the "whole"-force normal load. Convergence is
    monitored on mon (actuator forces, or accelerations in forward mode).
    """
    tr = tree(model)
    N, nj = geo.centre.shape[:2]
    nf = tr.s_joint.size
    use_friction = friction and nf > 0
    if laws is None and use_friction:
        laws = laws_from_model(model, eps=eps)

    # inside the loop only the forces are needed (loads, Newton) unless moments enter a load
    # or every iterate is kept: half the work per iteration
    full = keep_history or any(
        j.friction is not None and j.friction.moment_spacing for j in model.joints
    )

    if full:

        def evaluate(s):
            return lin.evaluate(s)
    else:
        F0, G, m0, ms = lin.force_map()
        Gf = G.reshape(N, nj * 3, -1)

        def evaluate(s):
            if not s.size:
                return F0, m0
            return (F0 + (Gf @ s[..., None]).reshape(N, nj, 3), m0 + (ms @ s[..., None])[..., 0])

    s = np.zeros((N, nf))
    if use_friction and s_init is not None:
        s = np.asarray(s_init, float).reshape(N, nf)
    W, mon = evaluate(s)
    history = [(mon, W)] if keep_history else []
    iterations = np.ones(N, dtype=int)
    iter_eng = np.ones(N, dtype=int)
    load = _normal_load(model, geo, W)
    if use_friction:
        bank = _law_bank(model, laws)
        rates = geo.rates
        affine = all(law.affine_in_load for _, law, _ in bank)
        if affine:
            offset_s = np.zeros((N, nf))
            slope = np.zeros((N, nf))
            joint_of_all = np.zeros(nf, dtype=int)
            for cols, law, joint_of in bank:
                offset_s[:, cols] = law(np.zeros((N, cols.size)), rates[:, cols])
                slope[:, cols] = law(np.ones((N, cols.size)), rates[:, cols]) - offset_s[:, cols]
                joint_of_all[cols] = joint_of
        newton = newton and all(
            j.friction is None or (j.friction.load == "whole" and not j.friction.moment_spacing)
            for j in model.joints
        )
        if newton:
            G = lin.force_jacobian()
            eye_f = np.eye(nf)
        done = np.zeros(N, bool)
        done_eng = np.full(N, engineering_tol <= 0.0)
        for it in range(2, max_iter + 1):
            s_fp = np.zeros((N, nf))
            if affine:  # s = a load + b with a, b fixed by the rates: two operations
                s_fp = slope * load[:, joint_of_all] + offset_s
            else:
                for cols, law, joint_of in bank:
                    s_fp[:, cols] = law(load[:, joint_of], rates[:, cols])
            if newton:
                if affine:
                    dphi = slope
                else:
                    dphi = np.zeros((N, nf))
                    for cols, law, joint_of in bank:
                        dphi[:, cols] = law(load[:, joint_of] + 1.0, rates[:, cols]) - s_fp[:, cols]
                F = W[:, :, :3]
                u = F / np.maximum(np.linalg.norm(F, axis=2, keepdims=True), 1e-300)
                dload = np.einsum("nji,njis->njs", u, G)
                jac = eye_f - dphi[:, :, None] * dload[:, tr.s_joint, :]
                s = s + np.linalg.solve(jac, (s_fp - s)[..., None])[..., 0]
            else:
                s = s_fp
            W, mon_new = evaluate(s)
            change = np.abs(mon_new - mon).max(axis=1)
            mon = mon_new
            if keep_history:
                history.append((mon, W))
            new_eng = ~done_eng & (change < engineering_tol)
            iter_eng[new_eng] = it
            done_eng |= new_eng
            ok = change <= atol + rtol * np.abs(mon).max(axis=1)
            new = ~done & ok
            iterations[new] = it
            done |= new
            if done.all() and done_eng.all():
                break
            load = _normal_load(model, geo, W)
        if not done.all():
            k = int(np.argmax(np.where(done, -np.inf, change)))
            raise ConvergenceError(
                f"friction iteration did not converge at {_where(t, k, offset)}: change "
                f"{change[k]:.3g} after {max_iter} iterations "
                f"(tolerance {atol:g} + {rtol:g} relative); friction coefficients too large?"
            )
    if not full:
        W, _ = lin.evaluate(s)
    tau = mon if tau_known is None else np.broadcast_to(np.asarray(tau_known, float), mon.shape)
    s_sel = np.zeros((nj, nf))
    s_sel[tr.s_joint, np.arange(nf)] = 1.0
    fpow = (s * geo.rates) @ s_sel.T
    slide = dot(geo.v_rel, geo.p_axis)  # sliding rate of P joints [m/s]
    act = [k for k, j in enumerate(model.joints) if j.actuated]
    drive_power = tau * slide[:, act]
    screw = np.zeros((N, nj))
    if use_friction:
        for k in _screw_joints(model):
            screw[:, k] = screw_torque(model.joints[k], load[:, k], slide[:, k], eps=eps)
    result = ReactionResult(
        tau=tau,
        wrench=W,
        friction=lin.friction(s),
        load=load,
        friction_power=fpow,
        drive_power=drive_power,
        screw_torque=screw,
        centre=geo.centre,
        iterations=iterations,
        iterations_engineering=iter_eng,
        joints=model.joint_names,
        actuators=tuple(model.joints[k].name for k in act),
        history=tuple(history),
        scalars=s,
    )
    return result, (mon if tau_known is not None else None)


def solve_forward(
    model,
    motion_bias: BodyMotion,
    com_jacobian: np.ndarray,
    tau: np.ndarray,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws: dict[str, FrictionLaw] | None = None,
    method: str = "tree",
    rtol: float = 1e-12,
    atol: float = 1e-12,
    max_iter: int = 100,
    eps: float = 1e-9,
    t=None,
    s_init=None,
    newton: bool = True,
):
    """Generalised accelerations and every reaction from the actuator forces (forward dynamics).

    The same member-by-member equations as :func:`solve_reactions` with the actuator forces
    known and the generalised accelerations unknown: each body's inertial wrench is
    ``diag(m, I) J_b qdd + (inertial wrench at qdd = 0)``.

    Parameters
    ----------
    motion_bias : BodyMotion
        Body motion at the actual (q, qd) and qdd = 0, N samples.
    com_jacobian : ndarray (N, nb, 6, nq)
        Map from qd to each body's (COM velocity [m/s], angular velocity [rad/s]).
    tau : ndarray (N, na)
        Actuator forces [N].
    method : {"tree", "full"}
        See :func:`solve_reactions`.
    s_init : ndarray (N, nf), optional
        Friction scalars to start the fixed point from (``result.scalars`` of a nearby solve).
    newton : bool
        Solve the friction fixed point by Newton's method (default) rather than by substitution.

    Returns
    -------
    qdd : ndarray (N, nq); result : ReactionResult (wrenches include friction and tau).
    """
    com, inertial, applied = body_wrenches(model, motion_bias, wrench_ext)
    N = com.shape[0]
    tau = np.broadcast_to(np.asarray(tau, float), (N, tree(model).n_act))
    geo = geometry(model, motion_bias, eps=eps)
    mass = np.array([b.mass for b in model.bodies])
    inertia = np.einsum(
        "nbij,bjk,nblk->nbil",
        motion_bias.R,
        np.array([b.inertia for b in model.bodies]),
        motion_bias.R,
    )
    K = np.empty_like(com_jacobian)
    K[:, :, :3] = mass[None, :, None, None] * com_jacobian[:, :, :3]
    K[:, :, 3:] = inertia @ com_jacobian[:, :, 3:]
    lin = _linear(
        model,
        motion_bias,
        geo,
        com,
        inertial,
        applied,
        method=method,
        t=t,
        eps=eps,
        tau_known=tau,
        K=K,
    )
    result, qdd = _iterate(
        model,
        geo,
        lin,
        friction=friction,
        laws=laws,
        rtol=rtol,
        atol=atol,
        engineering_tol=0.0,
        max_iter=max_iter,
        eps=eps,
        keep_history=False,
        t=t,
        tau_known=tau,
        s_init=s_init,
        newton=newton,
    )
    return qdd, result


def equilibrium_residual(
    model, motion: BodyMotion, result: ReactionResult, *, wrench_ext=None
) -> np.ndarray:
    """Residual (N, nb, 6) of every body's six Newton-Euler equations at a solution [N, N·m].

    Computed from the reported whole wrenches alone (independent of how they were solved):
    sum of joint wrenches on the body (moved to its COM) + applied - inertial.
    """
    com, inertial, applied = body_wrenches(model, motion, wrench_ext)
    res = applied - inertial
    for k, j in enumerate(model.joints):
        W = result.wrench[:, k]
        for name, sgn in ((j.child, 1.0), (j.parent, -1.0)):
            b = model.body_index(name)
            if b < 0:
                continue
            d = result.centre[:, k] - com[:, b]
            res[:, b, :3] += sgn * W[:, :3]
            res[:, b, 3:] += sgn * (W[:, 3:] + cross(d, W[:, :3]))
    return res
