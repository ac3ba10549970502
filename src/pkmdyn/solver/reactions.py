"""Every joint's reaction wrench and the actuator forces, by free-body equilibrium of each member.

The solver is generic: it knows joint types, bodies and loads (the model layer), never a
particular mechanism. Its input is every body's motion (:class:`BodyMotion`, from a mechanism's
kinematics); its output named result objects. Two ways to the one solution of the member
equations (docs/model.md §4): ``method="tree"`` (default, :mod:`pkmdyn.solver.tree`) and
``method="full"`` (:mod:`pkmdyn.solver.full`). The friction is then iterated with the reactions
(docs/model.md §6).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from types import SimpleNamespace

import numpy as np

from .._checks import finite_rows, flag, real_array
from ..errors import ConvergenceError, InputError, SingularityError
from ..model import Model
from ..spatial import cross, dot
from ..table import Table, summary_html, summary_text
from .forces import element_wrenches
from .friction import FrictionLaw, LawBank, law_bank, laws_from_model, screw_torque
from .full import full_linear
from .geometry import geometry
from .options import SolverOptions
from .tree import TreeLinear

__all__ = [
    "ForwardResult",
    "ReactionResult",
    "body_wrenches",
    "concatenate",
    "equilibrium_residual",
    "reaction_table",
    "solve_forward",
    "solve_reactions",
]

#: output order of joint types in tables (within a type: model order)
TYPE_ORDER = ("universal", "prismatic", "revolute", "spherical", "weld")
DEFAULT_OPTIONS = SolverOptions()


def body_wrenches(model, motion, wrench_ext=None, *, t=None):
    """COM positions and the right-hand side inertial - applied of every body.

    Parameters
    ----------
    wrench_ext : ndarray (N, 6) or (6,), optional
        External wrench on ``model.load_body`` at its frame origin, base frame [N, N·m].
    t : ndarray (N,), optional
        Sample times [s], for force elements read from a file (:mod:`pkmdyn.solver.forces`).

    Returns
    -------
    com : (N, nb, 3) [m]; inertial : (N, nb, 6) [N, N·m] (m a_c; I wd + w x I w about the COM);
    applied : (N, nb, 6) gravity, external wrench and force elements, about the COM.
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
    if model.forces:
        We, _ = element_wrenches(model, motion, t)
        applied[:, :, :3] += We[:, :, :3]
        applied[:, :, 3:] += We[:, :, 3:] + cross(motion.r - com, We[:, :, :3])
    return com, inertial, applied


@dataclass(frozen=True)
class ReactionResult:
    """Actuator forces, joint reactions and friction for N samples.

    Attributes
    ----------
    tau : ndarray (N, na)
        Actuator forces [N] of ``actuators`` along a prismatic joint's axis (positive pushing
        the child away from the parent), or torques [N·m] about a revolute joint's axis.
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
        tau_i times the actuated joint's rate (sliding [m/s] or turning [rad/s]) [W].
    screw_torque : ndarray (N, nj)
        Ball-screw friction torque [N·m] (eq. 20a), zero for joints without a screw.
    centre : ndarray (N, nj, 3)
        Joint centres [m].
    iterations : ndarray (N,) int
        Solves until the actuator forces met the tolerance (1 = frictionless, no friction).
    iterations_engineering : ndarray (N,) int
        The same with the engineering tolerance (``SolverOptions.engineering_tol``, 1 N).
    history : tuple of (tau, wrench)
        Every iteration's actuator forces and whole wrenches (when requested); history[0] is
        the frictionless solution.
    scalars : ndarray (N, nf)
        The friction scalars of the solution (a warm start for the next solve).
    joints, actuators : tuple of str
        Joint names (order of the joint axis) and actuated joints (order of tau).
    element_power : ndarray (N, ne) or None
        Power of each force element (``model.forces``) on the mechanism [W]; None without.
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
    joint_types: tuple[str, ...] = ()
    element_power: np.ndarray | None = None

    def joint(self, name: str) -> np.ndarray:
        """Whole wrench (N, 6) of joint ``name`` [N, N·m]."""
        try:
            return self.wrench[:, self.joints.index(name)]
        except ValueError:
            raise InputError(f"unknown joint '{name}' (joints: {', '.join(self.joints)})") from None

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.tau.shape[0]

    def to_table(self, t=None) -> Table:
        """The result as a labelled :class:`~pkmdyn.table.Table` (the dynamics.csv layout).

        Parameters
        ----------
        t : ndarray (N,), optional
            Sample times [s], the first column when given.
        """
        return reaction_table(self, t)

    def to_pandas(self, t=None):
        """:meth:`to_table` as a pandas DataFrame (needs ``pip install 'pkmdyn[pandas]'``)."""
        return self.to_table(t).to_pandas()

    def _summary_rows(self) -> list[tuple[str, str]]:
        rows = [
            ("samples", str(self.n)),
            ("joints", f"{len(self.joints)}: {_names(self.joints)}"),
        ]
        if self.n == 0:
            return rows
        peak = np.abs(self.tau).max(axis=0)
        rows.append(
            (
                "peak |tau|",
                ", ".join(f"{a} {p:.4g} N" for a, p in zip(self.actuators, peak, strict=False)),
            )
        )
        rows.append(
            (
                "iterations",
                f"at most {int(self.iterations.max())} "
                f"({int(self.iterations_engineering.max())} to 1 N)",
            )
        )
        f = np.linalg.norm(self.wrench[:, :, :3], axis=2).max(axis=0)
        m = np.linalg.norm(self.wrench[:, :, 3:], axis=2).max(axis=0)
        kf, km = int(np.argmax(f)), int(np.argmax(m))
        rows.append(("largest |F|", f"{f[kf]:.4g} N at {self.joints[kf]}"))
        rows.append(("largest |M|", f"{m[km]:.4g} N·m at {self.joints[km]}"))
        rows.append(("friction power", f"{self.friction_power.sum(axis=1).min():.4g} W at most"))
        if self.history:
            rows.append(("history", f"{len(self.history)} iterations kept"))
        return rows

    def __repr__(self) -> str:
        return summary_text("ReactionResult", self._summary_rows())

    def _repr_html_(self) -> str:
        return summary_html("ReactionResult", self._summary_rows())


def _names(names, most: int = 8) -> str:
    names = list(names)
    more = f", ... ({len(names) - most} more)" if len(names) > most else ""
    return ", ".join(names[:most]) + more


@dataclass(frozen=True)
class ForwardResult:
    """Forward dynamics of N samples: accelerations and every reaction.

    Attributes
    ----------
    qdd : ndarray (N, nq)
        Generalised accelerations [units of q per s²].
    reactions : ReactionResult
        Every joint's wrench (friction and the given actuator forces included).
    coordinates, coordinate_units : tuple of str
        Names and units of q (set by :func:`pkmdyn.forward_dynamics`; empty when unknown).
    """

    qdd: np.ndarray
    reactions: ReactionResult
    coordinates: tuple[str, ...] = ()
    coordinate_units: tuple[str, ...] = ()

    @property
    def n(self) -> int:
        """Number of samples."""
        return self.qdd.shape[0]

    def _coords(self) -> list[tuple[str, str]]:
        nq = self.qdd.shape[1]
        if len(self.coordinates) == nq and len(self.coordinate_units) == nq:
            return list(zip(self.coordinates, self.coordinate_units, strict=True))
        return [(f"q{i + 1}", "") for i in range(nq)]

    def to_table(self, t=None) -> Table:
        """The accelerations (``<coordinate>_ddot`` [units of q / s²]) then the reactions'
        columns (:meth:`ReactionResult.to_table`, the dynamics.csv layout).

        Parameters
        ----------
        t : ndarray (N,), optional
            Sample times [s], the first column when given.
        """
        tb = Table()
        if t is not None:
            tb.add("t", t, "s", "time")
        for i, (c, u) in enumerate(self._coords()):
            unit = f"{u}/s^2" if u else "units of q/s^2"
            tb.add(f"{c}_ddot", self.qdd[:, i], unit, f"generalised acceleration of {c}")
        rest = reaction_table(self.reactions)
        for name in rest.names:
            tb.add(name, rest[name], *rest.guide[name])
        return tb

    def to_pandas(self, t=None):
        """:meth:`to_table` as a pandas DataFrame (needs ``pip install 'pkmdyn[pandas]'``)."""
        return self.to_table(t).to_pandas()

    def _summary_rows(self) -> list[tuple[str, str]]:
        rows = [("samples", str(self.n))]
        if self.n:
            peak = np.abs(self.qdd).max(axis=0)
            rows.append(
                (
                    "peak |qdd|",
                    ", ".join(
                        f"{c} {p:.4g} {u + '/s²' if u else ''}".rstrip()
                        for (c, u), p in zip(self._coords(), peak, strict=True)
                    ),
                )
            )
        rows += [(f"reactions: {k}", v) for k, v in self.reactions._summary_rows()[1:]]
        return rows

    def __repr__(self) -> str:
        return summary_text("ForwardResult", self._summary_rows())

    def _repr_html_(self) -> str:
        return summary_html("ForwardResult", self._summary_rows())


def _check_options(options) -> SolverOptions:
    if options is None:
        return DEFAULT_OPTIONS
    if not isinstance(options, SolverOptions):
        raise InputError(f"options must be a SolverOptions, got {type(options).__name__}")
    return options


def _where(t, k, offset=0):
    """'sample k (t = ...)' for messages; k is block-local, offset the block's start."""
    return f"sample {k + offset}" + (f" (t = {t[k]:.6g} s)" if t is not None else "")


def _linear(model, geo, com, inertial, applied, *, method, t, tau_known=None, K=None, offset=0):
    """The linear part of the reaction problem for given friction scalars."""
    try:
        if method == "tree":
            return TreeLinear(model, geo, com, inertial, applied, tau_known=tau_known, K=K)
        return full_linear(model, geo, com, inertial, applied, tau_known=tau_known, K=K)
    except SingularityError as exc:
        if isinstance(exc.args[0], str):
            raise
        k = int(exc.args[0])
        raise SingularityError(f"reaction system singular at {_where(t, k, offset)}") from None


def _check_wrench(wrench_ext, N: int, name: str = "wrench_ext"):
    """The external wrench as (6,) or (N, 6) float64 [N, N·m], or None; InputError naming
    ``name`` for another type (:func:`pkmdyn._checks.real_array`) or shape (a row count that
    differs from the N samples names both lengths: nothing is truncated) or a value that is not
    finite (names the sample)."""
    if wrench_ext is None:
        return None
    we = real_array(wrench_ext, name, "(6,) or (N, 6) [N, N·m]")
    if we.ndim == 2 and we.shape[1] == 6 and we.shape[0] != N:
        raise InputError(
            f"{name} has {we.shape[0]} rows but there are {N} samples: give one row per sample "
            "or one (6,) wrench for all (nothing is truncated or repeated)"
        )
    if we.shape not in ((6,), (N, 6)):
        raise InputError(f"{name} must have shape (6,) or ({N}, 6), got {we.shape}")
    if not np.all(np.isfinite(we)):
        k = int(np.argmax(~np.isfinite(we.reshape(-1, 6)).all(axis=1)))
        at = "" if we.ndim == 1 else f", sample {k}"
        raise InputError(f"{name}{at}: values must be finite, got {we.reshape(-1, 6)[k].tolist()}")
    return we


def _check_times(t, N: int, name: str = "t"):
    """Sample times (N,) [s] as float64 for messages, or None; InputError naming ``name``
    for another type, shape or a value that is not finite."""
    if t is None:
        return None
    a = real_array(t, name, f"({N},) [s]")
    if a.shape != (N,):
        raise InputError(f"{name} must have shape ({N},), got {a.shape}")
    finite_rows(a, name)
    return a


def solve_reactions(
    model,
    motion,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws: dict[str, FrictionLaw] | LawBank | None = None,
    options: SolverOptions | None = None,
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
    laws : dict joint name -> FrictionLaw, or LawBank, optional
        Friction laws; default the model's own (Coulomb + viscous, exact sign).
    options : SolverOptions, optional
        Method and tolerances (default ``SolverOptions()``).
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
    opt = _check_options(options)
    motion = _check_motion(model, motion)
    N = motion.r.shape[0]
    wrench_ext = _check_wrench(wrench_ext, N)
    t = _check_times(t, N)
    friction = flag(friction, "friction")
    com, inertial, applied = body_wrenches(model, motion, wrench_ext, t=t)
    geo = geometry(model, motion, eps=opt.eps)
    lin = _linear(model, geo, com, inertial, applied, method=opt.method, t=t, offset=sample_offset)
    result, _ = _iterate(
        model,
        geo,
        lin,
        friction=friction,
        laws=laws,
        rtol=opt.rtol,
        atol=opt.atol_tau,
        engineering_tol=opt.engineering_tol,
        max_iter=opt.max_iter,
        eps=opt.eps,
        keep_history=keep_history,
        t=t,
        offset=sample_offset,
    )
    return _with_element_power(model, motion, result, t)


#: the fields of a body motion (pkmdyn.mechanisms.BodyMotion) and their trailing shapes
_MOTION = {"R": (3, 3), "r": (3,), "v": (3,), "a": (3,), "w": (3,), "wd": (3,)}


def _check_motion(model, motion):
    """``motion`` (a BodyMotion of N >= 1 samples of the model's nb bodies) with float64
    C-contiguous finite fields; InputError naming ``motion`` and the field otherwise."""
    if not isinstance(model, Model):
        raise InputError(
            f"model must be a Model (pkmdyn.load_model(name or file)), got {type(model).__name__}"
        )
    if not all(hasattr(motion, f) for f in _MOTION):
        raise InputError(
            "motion must be a BodyMotion (the 'bodies' of a mechanism's kinematics, fields "
            f"{', '.join(_MOTION)}), got {type(motion).__name__}"
        )
    nb = len(model.bodies)
    fields = {}
    for f, tail in _MOTION.items():
        a = real_array(getattr(motion, f), f"motion.{f}")
        N = fields["R"].shape[0] if fields else (a.shape[0] if a.ndim else 0)
        if a.shape != (N, nb, *tail) or N == 0:
            want = ", ".join(map(str, (N or "N", nb, *tail)))
            raise InputError(f"motion.{f} must have shape ({want}) (N >= 1), got {a.shape}")
        if not np.isfinite(a).all():
            k = int(np.argmax(~np.isfinite(a.reshape(N, -1)).all(axis=1)))
            raise InputError(f"motion.{f}: sample {k} is not finite")
        fields[f] = a
    if all(fields[f] is getattr(motion, f) for f in _MOTION):
        return motion
    if dataclasses.is_dataclass(motion):
        return dataclasses.replace(motion, **fields)
    return SimpleNamespace(**fields)


def _with_element_power(model, motion, result: ReactionResult, t) -> ReactionResult:
    if not model.forces:
        return result
    _, power = element_wrenches(model, motion, t)
    return dataclasses.replace(result, element_power=power)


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


def _normal_load(model, geo, W: np.ndarray) -> np.ndarray:
    """Normal load (N, nj) [N] of every joint from its whole reaction (docs/model.md §5 options).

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


def _screw_joints(model) -> list[int]:
    return [
        k
        for k, j in enumerate(model.joints)
        if j.friction is not None and j.friction.screw_radius is not None
    ]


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
    """The friction iteration (docs/model.md §6) on the linear problem ``lin`` (W(s), mon(s)).

    Fixed point (paper Fig. 11): s^{k+1} = law(load(W(s^k)), rates). With ``newton`` the same
    fixed point is solved by Newton's method (the laws' load derivative by a unit secant, exact
    for laws affine in the load); it needs the "whole"-force normal load. Convergence is
    monitored on mon (actuator forces, or accelerations in forward mode).
    """
    tr = model.topology
    N, nj = geo.centre.shape[:2]
    nf = tr.s_joint.size
    use_friction = friction and nf > 0
    if use_friction:
        bank = law_bank(model, laws if laws is not None else laws_from_model(model, eps=eps))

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
        rates = geo.rates
        affine = bank.affine
        if affine:
            offset_s = np.zeros((N, nf))
            slope = np.zeros((N, nf))
            joint_of_all = np.zeros(nf, dtype=int)
            for cols, law, joint_of in bank.groups:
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
                for cols, law, joint_of in bank.groups:
                    s_fp[:, cols] = law(load[:, joint_of], rates[:, cols])
            if newton:
                if affine:
                    dphi = slope
                else:
                    dphi = np.zeros((N, nf))
                    for cols, law, joint_of in bank.groups:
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
    hinge = np.array([model.joints[k].type == "revolute" for k in act], bool)
    drive_rate = np.where(hinge, dot(geo.w_rel, geo.p_axis)[:, act], slide[:, act])
    drive_power = tau * drive_rate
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
        joint_types=tuple(j.type for j in model.joints),
    )
    return result, (mon if tau_known is not None else None)


def solve_forward(
    model,
    motion_bias,
    com_jacobian: np.ndarray,
    tau: np.ndarray,
    *,
    wrench_ext=None,
    friction: bool = True,
    laws: dict[str, FrictionLaw] | LawBank | None = None,
    options: SolverOptions | None = None,
    t=None,
    s_init=None,
) -> ForwardResult:
    """Generalised accelerations and every reaction from the actuator forces (forward dynamics).

    The same member-by-member equations as :func:`solve_reactions` with the actuator forces
    known and the generalised accelerations unknown: each body's inertial wrench is
    ``diag(m, I) J_b qdd + (inertial wrench at qdd = 0)``.

    Parameters
    ----------
    model : Model
    motion_bias : BodyMotion
        Body motion at the actual (q, qd) and qdd = 0, N samples.
    com_jacobian : ndarray (N, nb, 6, nq)
        Map from qd to each body's (COM velocity [m/s], angular velocity [rad/s]).
    tau : ndarray (N, na)
        Actuator forces [N].
    wrench_ext, friction, laws : see :func:`solve_reactions`.
    options : SolverOptions, optional
        Method and tolerances (``rtol`` and ``atol_qdd`` on the accelerations, ``newton``).
    t : ndarray (N,), optional
        Sample times [s] for messages.
    s_init : ndarray (N, nf), optional
        Friction scalars to start the fixed point from (``result.scalars`` of a nearby solve).

    Returns
    -------
    ForwardResult
    """
    opt = _check_options(options)
    N = motion_bias.r.shape[0]
    wrench_ext = _check_wrench(wrench_ext, N)
    com, inertial, applied = body_wrenches(model, motion_bias, wrench_ext, t=t)
    tau = np.broadcast_to(np.asarray(tau, float), (N, model.topology.n_act))
    geo = geometry(model, motion_bias, eps=opt.eps)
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
    lin = _linear(model, geo, com, inertial, applied, method=opt.method, t=t, tau_known=tau, K=K)
    result, qdd = _iterate(
        model,
        geo,
        lin,
        friction=friction,
        laws=laws,
        rtol=opt.rtol,
        atol=opt.atol_qdd,
        engineering_tol=0.0,
        max_iter=opt.max_iter,
        eps=opt.eps,
        keep_history=False,
        t=t,
        tau_known=tau,
        s_init=s_init,
        newton=opt.newton,
    )
    return ForwardResult(qdd=qdd, reactions=_with_element_power(model, motion_bias, result, t))


def equilibrium_residual(
    model, motion, result: ReactionResult, *, wrench_ext=None, t=None
) -> np.ndarray:
    """Residual (N, nb, 6) of every body's six Newton-Euler equations at a solution [N, N·m].

    Computed from the reported whole wrenches alone (independent of how they were solved):
    sum of joint wrenches on the body (moved to its COM) + applied - inertial; ``t`` [s] for
    force elements read from a file.
    """
    com, inertial, applied = body_wrenches(model, motion, wrench_ext, t=t)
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


def _wrench_columns(table: Table, joint: str, tag: str, wrench: np.ndarray, what: str) -> None:
    for c, comp in enumerate(("F_x", "F_y", "F_z", "M_x", "M_y", "M_z")):
        table.add(
            f"{joint}_{tag}{comp}",
            wrench[:, c],
            "N" if comp[0] == "F" else "N*m",
            f"{joint} {what}, base {comp[-1].upper()}",
        )


def reaction_table(res: ReactionResult, t=None) -> Table:
    """The columns of ``dynamics.csv`` from a ReactionResult (see the column guide).

    Joints are listed by type (universal, prismatic, revolute, spherical, weld), in model order
    within a type.
    """
    tb = Table()
    if t is not None:
        tb.add("t", t, "s", "time")
    jt = dict(zip(res.joints, res.joint_types, strict=False))
    kinds = [jt.get(a, "prismatic") for a in res.actuators]
    for i, (a, kind) in enumerate(zip(res.actuators, kinds, strict=True)):
        if kind == "revolute":
            tb.add(f"tau{i + 1}", res.tau[:, i], "N*m", f"actuator torque of {a} about its axis")
        else:
            tb.add(
                f"tau{i + 1}",
                res.tau[:, i],
                "N",
                f"actuator force of {a} along its axis, + pushes the platform away from the base",
            )
    types = res.joint_types or ("",) * len(res.joints)
    order = sorted(
        range(len(res.joints)),
        key=lambda k: (TYPE_ORDER.index(types[k]) if types[k] in TYPE_ORDER else 99, k),
    )
    names = [res.joints[k] for k in order]
    for k, j in zip(order, names, strict=True):
        _wrench_columns(
            tb,
            j,
            "",
            res.wrench[:, k],
            "whole reaction (parent on child, incl. friction) at the joint centre",
        )
    for k, j in zip(order, names, strict=True):
        _wrench_columns(tb, j, "fric_", res.friction[:, k], "friction part of the reaction")
        tb.add(f"{j}_load", res.load[:, k], "N", f"{j} normal load used by its friction law")
        tb.add(
            f"{j}_fric_power",
            res.friction_power[:, k],
            "W",
            f"power of {j}'s friction on the mechanism (<= 0)",
        )
    for k, j in zip(order, names, strict=True):
        if j in res.actuators:
            tb.add(
                f"{j}_screw_torque",
                res.screw_torque[:, k],
                "N*m",
                f"{j} ball-screw friction torque (eq. 20a), internal, for motor sizing",
            )
    for i, a in enumerate(res.actuators):
        tb.add(
            f"drive_power{i + 1}",
            res.drive_power[:, i],
            "W",
            f"tau{i + 1} times the {a} sliding rate",
        )
    tb.add("iterations", res.iterations, "-", "solves until converged (1 = frictionless)")
    return tb
