"""Identification of the joints' friction coefficients from measured actuator forces.

The friction of a joint is linear in its coefficients once the joint's normal load is known
(docs/model.md §5): the friction scalars of joint j are
``s = -r (mu_c N_j sgn(rate) + mu_v r rate)`` (radius r = 1 for sliding joints), and the
actuator forces are affine in the friction scalars, ``tau = tau0 + T s``, with ``tau0`` the
frictionless solution and ``T`` (N, na, nf) the exact sensitivity of the reaction solver
(:meth:`pkmdyn.solver.tree.TreeLinear.force_map`). For groups g of joints that share
(mu_c_g, mu_v_g)::

    tau_measured - tau0 = sum_g (mu_c_g A_g + mu_v_g B_g),
    A_g = T[:, :, cols_g] (-r N sgn(rate)),   B_g = T[:, :, cols_g] (-r² rate),

a linear least-squares problem in 2 n_groups unknowns over N na equations. The loads N_j
depend on the friction itself (they are the magnitudes of the whole reactions), so the loads
are recomputed from the current estimate and the fit repeated until the coefficients stop
changing.

Groups whose regressor columns are zero (a joint that never moves) or nearly collinear with
others (the trajectory cannot separate them) get no estimate: they are reported as not
identifiable and keep the model's own coefficients in the loads and in ``tau_fit``.
"""

from __future__ import annotations

import functools
import math
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from .._checks import finite_rows, real_array, real_number
from ..errors import ConvergenceError, InputError, ModelError
from ..mechanisms import mechanism_for
from ..solver import CoulombViscous, SolverOptions, Stribeck, geometry, sign
from ..solver.friction import LUGRE_SIGMA0, LUGRE_SIGMA1
from ..solver.reactions import _check_wrench, _linear, _normal_load, body_wrenches
from ..trajectory import Trajectory

__all__ = [
    "GROUPINGS",
    "ID_LAWS",
    "IdentificationResult",
    "coulomb_laws",
    "friction_groups",
    "identify",
    "run_identify",
]

#: the built-in groupings of joints (``groups=`` of :func:`identify`)
GROUPINGS = ("type", "joint", "all")
#: the laws :func:`identify` fits (``law=``) and each one's coefficients per group
ID_LAWS = {
    "coulomb_viscous": ("mu_c", "mu_v"),
    "stribeck": ("mu_c", "mu_s", "v_s", "mu_v"),
    "lugre": ("mu_c", "mu_s", "v_s", "mu_v"),
}
#: default Stribeck speed [m/s or rad/s] of a joint whose model gives none (as make_law)
V_S_DEFAULT = 0.005
#: smallest Stribeck speed the nonlinear fit may reach [m/s or rad/s] (bound v_s > 0)
V_S_MIN = 1e-9
#: largest friction coefficient (mu_c, mu_s) the nonlinear fit may reach [-]
MU_MAX = 2.0
#: residual evaluations per chunk of the nonlinear fit, and the relative cost decrease over
#: a chunk below which the cost counts as converged [-]
CHUNK = 25
STALL = 1e-10
#: scaled singular values below RCOND * the largest mark columns the data cannot separate
RCOND = 1e-6
#: a right singular vector component above this names a column of an inseparable set
NULL_COMPONENT = 0.1
#: largest standard error, as a fraction of the estimate, of a "determined" coefficient
REL_STD_MAX = 0.01


@dataclass(frozen=True)
class IdentificationResult:
    """Fitted friction coefficients and the quality of the fit.

    Attributes
    ----------
    groups : dict
        ``{group name: {"joints": tuple of joint names, "mu_c": float [-] or None,
        "mu_v": float [N·s/m] or None, "mu_c_std": float or None, "mu_v_std": float or None,
        "identifiable": bool, "reason": str}}``. A group that is not identifiable has ``None``
        in place of every number (never a silent value) and a one-line ``reason``.
    residual_rms_N : float
        RMS of ``tau_measured - tau_fit`` over all samples and actuators [N].
    iterations : int
        Load updates and refits until the coefficients changed less than ``tol``.
    condition : float
        2-norm condition number of the column-scaled regressor of the identifiable groups [-]
        (``inf`` when none is identifiable).
    tau_fit : ndarray (N, na)
        Actuator forces of the model with the fitted coefficients (non-identifiable groups at
        the model's values), by the library's inverse dynamics [N].
    inseparable : tuple of tuple of str
        Sets of groups the trajectory cannot tell apart (one group alone: it is not excited).
    dof : int
        Degrees of freedom of the residual (equations - unknowns).
    """

    groups: dict
    residual_rms_N: float
    iterations: int
    condition: float
    tau_fit: np.ndarray
    inseparable: tuple = ()
    dof: int = 0
    joint_groups: dict = field(default_factory=dict)
    law: str = "coulomb_viscous"
    v_r: float | None = None

    @property
    def keys(self) -> tuple[str, ...]:
        """The fitted coefficients of each group (``ID_LAWS[law]``)."""
        return ID_LAWS[self.law]

    def to_json(self) -> dict:
        """JSON-ready summary (the ``identification.json`` layout).

        ``{"groups": {name: {"mu_c", "mu_v", "mu_c_std", "mu_v_std", "identifiable",
        "joints", "reason"}}, "residual_rms_N", "iterations", "condition", "inseparable"}``;
        numbers of non-identifiable groups are ``null``.
        """
        groups = {}
        names = [*self.keys, *(k + "_std" for k in self.keys), "identifiable"]
        names += [k + "_determined" for k in self.keys] + ["reason"]
        for name, g in self.groups.items():
            groups[name] = {
                k: (None if isinstance(g[k], float) and not math.isfinite(g[k]) else g[k])
                for k in names
            }
            groups[name]["joints"] = list(g["joints"])
        return {
            "law": self.law,
            "v_r": self.v_r,
            "groups": groups,
            "residual_rms_N": float(self.residual_rms_N),
            "iterations": int(self.iterations),
            "condition": float(self.condition) if math.isfinite(self.condition) else None,
            "inseparable": [list(s) for s in self.inseparable],
        }

    def coefficients(self, model=None) -> dict[str, tuple[float, float]]:
        """Fitted ``{joint name: (mu_c [-], mu_v [N·s/m])}`` of the joints of identifiable
        groups. With ``model``, a coefficient that is not determined (see
        :func:`identify`'s ``rel_std_max``) or negative keeps the model's value."""
        out = {}
        for g in self.groups.values():
            if not g["identifiable"]:
                continue
            for j in g["joints"]:
                vals = [g["mu_c"], g["mu_v"]]
                if model is not None:
                    spec = model.joints[model.joint_names.index(j)].friction
                    for i, key in enumerate(("mu_c", "mu_v")):
                        if not g[f"{key}_determined"] or vals[i] < 0:
                            vals[i] = getattr(spec, key)
                out[j] = (vals[0], vals[1])
        return out

    def parameters(self, model) -> dict[str, dict]:
        """Friction table entries of the identified joints: ``{joint: {"mu_c", "mu_v"}}`` for
        the Coulomb-viscous fit; with ``law`` "stribeck" also ``"law"``, ``"mu_s"`` [-],
        ``"v_s"`` [m/s or rad/s]; "lugre" adds ``"sigma0"`` [1/m or 1/rad] and ``"sigma1"``
        [s/m or s/rad], the values the model's law uses (its own, else the library defaults:
        not identifiable from steady data). A coefficient that is not determined or negative
        keeps the model's value (mu_s and v_s go together: either both fitted or both the
        model's, mu_s = mu_c when the model has no Stribeck rise)."""
        out = {}
        for j, (mu_c, mu_v) in self.coefficients(model).items():
            entry = {"mu_c": mu_c, "mu_v": mu_v}
            if self.law != "coulomb_viscous":
                g = self.groups[self.joint_groups[j]]
                joint = model.joints[model.joint_names.index(j)]
                mu_s0, v_s0 = _model_stribeck(joint.friction)
                fitted = all(g[f"{k}_determined"] and g[k] >= 0 for k in ("mu_s", "v_s"))
                entry["law"] = self.law
                if fitted:
                    entry["mu_s"], entry["v_s"] = g["mu_s"], g["v_s"]
                else:
                    entry["mu_s"] = mu_s0 if mu_s0 is not None else mu_c
                    entry["v_s"] = v_s0
                if self.law == "lugre":
                    spec = joint.friction
                    entry["sigma0"] = spec.sigma0 if spec.sigma0 is not None else LUGRE_SIGMA0
                    entry["sigma1"] = spec.sigma1 if spec.sigma1 is not None else LUGRE_SIGMA1
            out[j] = entry
        return out

    def fitted_laws(self, model, *, eps: float = 1e-9) -> dict:
        """The friction laws of the fitted model (every joint with friction): fitted
        coefficients of the identified joints, the model's for the others (as
        :meth:`parameters`), the fit's sign form (``v_r``, else the exact sign with ``eps``)."""
        par = self.parameters(model)
        laws = {}
        for j in model.joints:
            f = j.friction
            if f is None:
                continue
            r = 1.0 if j.type == "prismatic" else f.radius
            e = par.get(j.name)
            if self.law == "coulomb_viscous":
                mu_c, mu_v = (e["mu_c"], e["mu_v"]) if e else (f.mu_c, f.mu_v)
                laws[j.name] = CoulombViscous(r, eps, self.v_r, mu_c=mu_c, mu_v=mu_v)
                continue
            if e is None:
                mu_s0, v_s0 = _model_stribeck(f)
                e = {"mu_c": f.mu_c, "mu_v": f.mu_v, "v_s": v_s0}
                e["mu_s"] = mu_s0 if mu_s0 is not None else f.mu_c
            laws[j.name] = Stribeck(
                r, eps, self.v_r, mu_c=e["mu_c"], mu_s=e["mu_s"], v_s=e["v_s"], mu_v=e["mu_v"]
            )
        return laws

    def identified_model_toml(self, model) -> str:
        """The model's TOML text with the fitted coefficients of the identified joints.

        The source text (preset or file, ``model.source``) is kept as it is — comments and
        layout included — except the friction entries of the joints of identifiable groups
        (``mu_c``, ``mu_v``; for a Stribeck or LuGre fit also ``law``, ``mu_s``, ``v_s`` and,
        for LuGre, the kept ``sigma0``, ``sigma1``: see :meth:`parameters`), and a leading
        comment that lists each group's fit. Coefficients that are not determined, or
        negative, and groups that are not identifiable keep the model's values (the comment
        says so).

        Raises
        ------
        ModelError
            The model's source text is not available, or a joint's friction cannot be found.
        """
        head = [f"# pkmdyn identify: friction fitted to measured forces (from {model.source})"]
        for name, g in self.groups.items():
            if not g["identifiable"]:
                head.append(f"#   {name}: kept at the model's values ({g['reason']})")
                continue
            parts = []
            for key in self.keys:
                kept = not g[f"{key}_determined"] or g[key] < 0
                parts.append(
                    f"{key} = {g[key]:.6g} +- {g[f'{key}_std']:.2g}"
                    + (" (not used: kept at the model's value)" if kept else "")
                )
            head.append(f"#   {name} ({', '.join(g['joints'])}): " + "; ".join(parts))
        head.append(
            f"#   law {self.law}, sign "
            + (f"tanh(rate / {self.v_r:g})" if self.v_r is not None else "exact")
            + f"; residual RMS {self.residual_rms_N:.6g} N, condition {self.condition:.4g}, "
            f"{self.iterations} iterations"
        )
        if self.law == "lugre":
            head.append(
                "#   LuGre sigma0, sigma1 are not identifiable from steady (inverse-dynamics) "
                "data: kept at the model's values"
            )
        text = _rewrite_toml(_source_text(model), self.parameters(model))
        return "\n".join(head) + "\n" + text


# ----------------------------------------------------------------------------- groups
def friction_groups(model, groups="type") -> dict[str, tuple[str, ...]]:
    """The joints with friction grouped for identification.

    Parameters
    ----------
    model : Model
    groups : {"type", "joint", "all"} or mapping
        ``"type"``: one group per joint type (``universal``, ``prismatic`` for the actuated
        prismatic joints, ``prismatic_passive`` for the others, ``spherical``, ``revolute``);
        ``"joint"``: one group per joint; ``"all"``: one group; or a mapping
        ``{group name: [joint names]}``.

    Returns
    -------
    dict group name -> tuple of joint names (model order).
    """
    fric = [j for j in model.joints if j.friction is not None]
    if not fric:
        raise InputError(f"model '{model.name}': no joint has friction; nothing to identify")
    if isinstance(groups, Mapping):
        out = {str(k): tuple(v) for k, v in groups.items()}
        known = {j.name for j in fric}
        seen: set = set()
        for g, names in out.items():
            for n in names:
                if n not in known:
                    raise InputError(
                        f"groups['{g}']: joint '{n}' has no friction or does not exist "
                        f"(joints with friction: {', '.join(sorted(known))})"
                    )
                if n in seen:
                    raise InputError(f"groups['{g}']: joint '{n}' is in two groups")
                seen.add(n)
            if not names:
                raise InputError(f"groups['{g}']: empty group")
        return out
    if groups == "joint":
        return {j.name: (j.name,) for j in fric}
    if groups == "all":
        return {"all": tuple(j.name for j in fric)}
    if groups == "type":
        out: dict = {}
        for j in fric:
            key = j.type
            if j.type == "prismatic" and not j.actuated:
                key = "prismatic_passive"
            out.setdefault(key, []).append(j.name)
        return {k: tuple(v) for k, v in out.items()}
    raise InputError(f"groups must be one of {', '.join(GROUPINGS)} or a mapping, got {groups!r}")


# ----------------------------------------------------------------------------- the fit
def coulomb_laws(model, coef: dict[str, tuple[float, float]], eps: float = 1e-9) -> dict:
    """CoulombViscous laws of every joint with friction: ``coef`` maps a joint name to
    (mu_c [-], mu_v [N·s/m]); joints not in it keep the model's values. Radius 1 for sliding
    joints, the model's friction radius [m] otherwise; ``eps`` the exact-sign threshold."""
    laws = {}
    for j in model.joints:
        if j.friction is None:
            continue
        mu_c, mu_v = coef.get(j.name, (j.friction.mu_c, j.friction.mu_v))
        radius = 1.0 if j.type == "prismatic" else j.friction.radius
        laws[j.name] = CoulombViscous(radius=radius, eps=eps, mu_c=mu_c, mu_v=mu_v)
    return laws


def _model_stribeck(spec) -> tuple[float | None, float]:
    """(mu_s [-] or None, v_s [m/s or rad/s]) of a joint's model friction as make_law uses
    them: mu_s only for a stribeck or lugre law with mu_s and mu_c given (None: no rise)."""
    mu_s = spec.mu_s if (spec.law in ("stribeck", "lugre") and spec.mu_s and spec.mu_c) else None
    return mu_s, (spec.v_s or V_S_DEFAULT)


def _separable(X, parts, col_group: np.ndarray, names: list[str], rcond: float):
    """Groups whose columns of X the data cannot separate (zero or nearly collinear).

    ``parts`` (ncol,) is, per column, the sum of the norms of the friction scalars'
    contributions to it: a column is zero when its norm is below ``rcond`` times that (no
    excitation, or contributions that cancel), whatever its units. Returns the set of bad
    group indices and the list of inseparable sets (group names)."""
    norms = np.linalg.norm(X, axis=0)
    bad: set = set()
    sets: list = []
    zero = norms <= rcond * parts
    for c in np.flatnonzero(zero):
        g = int(col_group[c])
        if g not in bad:
            bad.add(g)
            sets.append((names[g],))
    live = np.flatnonzero(~zero)
    if live.size:
        Xs = X[:, live] / norms[live]
        _, sv, vt = np.linalg.svd(Xs, full_matrices=False)
        for k in np.flatnonzero(sv < rcond * sv[0]):
            members = sorted(
                {int(col_group[live[c]]) for c in np.flatnonzero(np.abs(vt[k]) > NULL_COMPONENT)}
            )
            new = tuple(names[g] for g in members)
            if new not in sets:
                sets.append(new)
            bad.update(members)
    return bad, sets


def _single_blas(fn):
    """Run ``fn`` with one BLAS thread: the fit's many small dense solves (SVDs of a few
    thousand x 16 Jacobians) are ~100x slower with threads contending on a shared machine."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with threadpool_limits(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper


@_single_blas
def identify(
    model,
    traj,
    tau_measured,
    *,
    wrench_ext=None,
    groups="type",
    max_iter: int = 20,
    tol: float = 1e-10,
    rcond: float = RCOND,
    rel_std_max: float = REL_STD_MAX,
    options: SolverOptions | None = None,
    law: str = "coulomb_viscous",
    v_r: float | None = None,
) -> IdentificationResult:
    """Fit friction coefficients per group of joints to measured actuator forces.

    ``law="coulomb_viscous"`` fits (mu_c, mu_v) per group: linear least squares on the
    frictionless loads, then Gauss-Newton on the converged loads. ``law="stribeck"`` fits
    (mu_c, mu_s, v_s, mu_v) of :class:`pkmdyn.solver.Stribeck` per group by
    :func:`scipy.optimize.least_squares` (trust-region reflective, bounds mu >= 0,
    v_s >= 1e-9) on ``tau_measured - tau(theta)``, the loads re-solved from the fitted laws at
    every evaluation (the converged friction fixed point; its Jacobian by the implicit
    function theorem), starting from the Coulomb-viscous fit with mu_s = 1.2 mu_c and the
    model's v_s (default 0.005). ``law="lugre"`` is the same fit: the steady state of
    :class:`pkmdyn.solver.friction.LuGre` is that Stribeck law with mu_v = sigma2. Its
    bristle stiffness and damping sigma0, sigma1 do not enter steady (inverse-dynamics)
    forces, so they are not identifiable from such data and are kept at the model's values.

    Parameters
    ----------
    model : Model
    traj : Trajectory
        The measured motion: ``q``, ``qd``, ``qdd`` (N, nq) in the mechanism's units, ``t``
        (N,) [s].
    tau_measured : ndarray (N, na)
        Measured actuator forces [N], the model's actuator order and sign convention.
    wrench_ext : ndarray (6,) or (N, 6), optional
        External wrench on the model's load body at its origin, base frame [N, N·m] (the
        model's ``wrench_ext`` for its process load; None for none).
    groups : {"type", "joint", "all"} or mapping
        Joints sharing one (mu_c, mu_v), see :func:`friction_groups`.
    max_iter : int
        Most load updates and refits (ConvergenceError beyond).
    tol : float
        Convergence: every coefficient's change times its regressor column's norm is at most
        ``tol`` times the norm of the fitted friction force (a relative change) [-].
    rcond : float
        Scaled singular values below ``rcond`` times the largest mark groups the trajectory
        cannot separate [-].
    rel_std_max : float
        A coefficient counts as determined (``mu_c_determined``, ``mu_v_determined``) when its
        standard error is at most this fraction of its estimate [-]; 0.01 makes a 5 % error a
        5-sigma event.
    options : SolverOptions, optional
        Reaction-solver method and rate threshold ``eps`` (default ``SolverOptions()``).
    law : {"coulomb_viscous", "stribeck", "lugre"}
        The friction law fitted (see above).
    v_r : float, optional
        Sign form of the fitted law: None for the exact sign (rates below ``options.eps``
        count as zero), else tanh(rate / v_r) with v_r [m/s or rad/s] (the simulated plant's
        regularised sign, :func:`pkmdyn.sim.true_friction_plant` uses 1e-3). It must match
        the data's friction for the fit to be unbiased near velocity reversals.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    InputError
        Shapes or values of the inputs (the message names the argument and sample).
    ConvergenceError
        The coefficients still changed after ``max_iter`` refits.
    """
    opt = options if options is not None else SolverOptions()
    if not isinstance(opt, SolverOptions):
        raise InputError(f"options must be a SolverOptions, got {type(opt).__name__}")
    if isinstance(max_iter, bool) or not (isinstance(max_iter, int) and max_iter >= 1):
        raise InputError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    tol = real_number(tol, "tol")
    rcond = real_number(rcond, "rcond")
    rel_std_max = real_number(rel_std_max, "rel_std_max")
    if not isinstance(law, str) or law not in ID_LAWS:
        raise InputError(f"law must be one of {', '.join(ID_LAWS)}, got {law!r}")
    v_r = real_number(v_r, "v_r", unit="m/s or rad/s", none=True)
    mech = mechanism_for(model)
    if not isinstance(traj, Trajectory):
        raise InputError(
            f"traj must be a Trajectory (the measured motion), got {type(traj).__name__}"
        )
    q, qd, qdd = traj.q, traj.qd, traj.qdd
    N = q.shape[0]
    na = model.topology.n_act
    tau_m = real_array(tau_measured, "tau_measured", f"({N}, {na}) [N]")
    if tau_m.shape != (N, na):
        raise InputError(
            f"tau_measured must have shape ({N}, {na}) (samples of the trajectory, actuators "
            f"{', '.join(model.actuators)}), got {tau_m.shape}"
        )
    finite_rows(tau_m, "tau_measured")
    if not tau_m.any():
        raise InputError(
            f"tau_measured is zero at all {N} samples: no measured force, nothing to identify "
            "(a file of zeros, or the wrong columns?)"
        )
    t = getattr(traj, "t", None)
    we = _check_wrench(wrench_ext, N)

    gmap = friction_groups(model, groups)
    gnames = list(gmap)
    ng = len(gnames)
    tr = model.topology
    jidx = {j.name: k for k, j in enumerate(model.joints)}
    group_of_joint = np.full(tr.nj, -1)
    for g, names in enumerate(gnames):
        for n in gmap[names]:
            group_of_joint[jidx[n]] = g
    scal_group = group_of_joint[tr.s_joint]  # (nf,) group of each friction scalar, -1: none
    radius = np.array(
        [
            1.0 if model.joints[k].type == "prismatic" else model.joints[k].friction.radius
            for k in tr.s_joint
        ]
    )

    # the linear problem once: frictionless forces and their exact friction sensitivity
    kin = mech.inverse(q, qd, qdd)
    com, inertial, applied = body_wrenches(model, kin.bodies, we)
    geo = geometry(model, kin.bodies, eps=opt.eps)
    lin = _linear(model, geo, com, inertial, applied, method=opt.method, t=t)
    F0, G, m0, T = lin.force_map()
    if v_r is None:
        rates = np.where(np.abs(geo.rates) < opt.eps, 0.0, geo.rates)
        sg = sign(rates, eps=opt.eps)
    else:  # the laws' regularised sign uses the raw rates
        rates = np.asarray(geo.rates, float)
        sg = np.tanh(rates / v_r)
    moments = any(j.friction is not None and j.friction.moment_spacing for j in model.joints)

    def loads(s):
        if moments:
            W, _ = lin.evaluate(s)
        else:
            W = F0 + np.einsum("njif,nf->nji", G, s)
        return _normal_load(model, geo, W)

    # regressor columns: (mu_c, mu_v) of each group
    y = (tau_m - m0).reshape(-1)
    Bv = -(radius**2) * rates  # (N, nf): d s / d mu_v

    # excitation: rates below eps count as zero even with the regularised sign (a joint at
    # rest in round-off is not excited, whatever tanh makes of 1e-16 m/s)
    moving = np.abs(geo.rates) >= opt.eps
    sg_x, Bv_x = sg * moving, Bv * moving

    def regressor(L):
        Ac = -radius * L[:, tr.s_joint] * sg_x  # (N, nf): d s / d mu_c
        X = np.zeros((N, na, 2 * ng))
        for g in range(ng):
            cols = np.flatnonzero(scal_group == g)
            X[:, :, 2 * g] = np.einsum("naf,nf->na", T[:, :, cols], Ac[:, cols])
            X[:, :, 2 * g + 1] = np.einsum("naf,nf->na", T[:, :, cols], Bv_x[:, cols])
        return X.reshape(N * na, 2 * ng), Ac

    def part_norms(Ac, Bv=Bv_x):
        """Per column: sum over its scalars of the norm of each scalar's contribution."""
        out = np.zeros(2 * ng)
        cn = np.linalg.norm(T, axis=1)  # (N, nf): |T[n, :, f]|
        for g in range(ng):
            cols = np.flatnonzero(scal_group == g)
            out[2 * g] = np.linalg.norm(cn[:, cols] * Ac[:, cols], axis=0).sum()
            out[2 * g + 1] = np.linalg.norm(cn[:, cols] * Bv[:, cols], axis=0).sum()
        return out

    model_c = np.zeros(2 * ng)
    for g, name in enumerate(gnames):
        spec = model.joints[jidx[gmap[name][0]]].friction
        model_c[2 * g], model_c[2 * g + 1] = spec.mu_c, spec.mu_v
    nf = tr.s_joint.size
    col_group = np.repeat(np.arange(ng), 2)

    def coef_per_scalar(c_all):
        """(mu_c, mu_v) of every friction scalar (nf,), (nf,); model values outside groups."""
        mc = np.array([model.joints[k].friction.mu_c for k in tr.s_joint], float)
        mv = np.array([model.joints[k].friction.mu_v for k in tr.s_joint], float)
        inside = scal_group >= 0
        mc[inside] = c_all[2 * scal_group[inside]]
        mv[inside] = c_all[2 * scal_group[inside] + 1]
        return mc, mv

    def solve_scalars(c_all, s):
        """Converged friction scalars (N, nf) at coefficients c_all: the fixed point
        s = -r (mu_c L(s) sgn + mu_v r rate) (docs/model.md §6), from the start s."""
        mc, mv = coef_per_scalar(c_all)
        return fixed_point(mc * (-radius * sg), mv * Bv, s, c_all)

    def fixed_point(slope, visc, s, c_all):
        """The fixed point s = slope L(s) + visc (N, nf) from the start s."""
        for _ in range(200):
            L = loads(s)
            s_new = slope * L[:, tr.s_joint] + visc
            step = np.abs(s_new - s).max()
            s = s_new
            if step <= 1e-15 * max(np.abs(s).max(), 1e-300):
                return s, loads(s)
        raise ConvergenceError(
            f"friction identification: the load iteration at mu = {c_all.tolist()} did not "
            f"converge in 200 iterations (last change {step:.3g}); coefficients too large?"
        )

    def dload_ds(s, L):
        """d L_j / d s_f (N, nj, nf) at s: exact for force-only loads, central differences
        when a moment enters a load."""
        if moments:
            h = 1e-6 * max(np.abs(s).max(), 1e-3)
            out = np.empty((N, tr.nj, nf))
            for f in range(nf):
                e = np.zeros(nf)
                e[f] = h
                out[:, :, f] = (loads(s + e) - loads(s - e)) / (2 * h)
            return out
        F = F0 + np.einsum("njif,nf->nji", G, s)
        for k, j in enumerate(model.joints):
            if j.friction is not None and j.type == "prismatic" and j.friction.load != "whole":
                e = geo.p_axis[:, k]
                F[:, k] -= np.einsum("ni,ni->n", F[:, k], e)[:, None] * e
        u = F / np.maximum(np.linalg.norm(F, axis=2, keepdims=True), 1e-300)
        return np.einsum("nji,njif->njf", u, G)

    def jacobian(c_all, s, L):
        """d tau / d c (N na, 2 ng) with the loads' feedback: ds/dc = (I - a dL/ds)^-1 X0."""
        mc, _ = coef_per_scalar(c_all)
        Ac = -radius * L[:, tr.s_joint] * sg
        X0 = np.zeros((N, nf, 2 * ng))
        for g in range(ng):
            cols = np.flatnonzero(scal_group == g)
            X0[:, cols, 2 * g] = Ac[:, cols]
            X0[:, cols, 2 * g + 1] = Bv[:, cols]
        return feedback(mc * (-radius * sg), X0, s, L)

    def feedback(slope, X0, s, L):
        """d tau / d theta (N na, k) from the direct sensitivities X0 (N, nf, k) at fixed
        loads: ds/dtheta = (I - slope dL/ds)^-1 X0 (implicit function theorem)."""
        D = slope[:, :, None] * dload_ds(s, L)[:, tr.s_joint, :]
        dsdc = np.linalg.solve(np.eye(nf)[None] - D, X0)
        return np.einsum("naf,nfk->nak", T, dsdc).reshape(N * na, X0.shape[2])

    # structure from the frictionless loads: which groups the trajectory can separate
    s0 = np.zeros((N, nf))
    L0 = loads(s0)
    X, Ac0 = regressor(L0)
    bad_groups, sets = _separable(X, part_norms(Ac0), col_group, gnames, rcond)
    if len(bad_groups) == ng:  # nothing to fit: an error, not a result of None everywhere
        if not moving.any():
            why = f"no joint moves (every joint rate is below eps = {opt.eps:g} m/s or rad/s)"
        elif set(col_group[np.linalg.norm(X, axis=0) <= rcond * part_norms(Ac0)]) >= set(
            range(ng)
        ):  # every group has a column the data leave at zero
            why = "no group is excited (the moving joints carry no normal load)"
        else:
            why = "the groups cannot be told apart on this trajectory (collinear columns: " + (
                "; ".join(" + ".join(g) for g in sets if len(g) > 1) or "within a group"
            ) + ")"
        raise InputError(
            f"identify: no friction coefficient is identifiable from these {N} samples: {why}; "
            "use a trajectory that moves the joints under load"
        )
    fit_cols = np.flatnonzero(~np.isin(col_group, sorted(bad_groups)))
    fixed_cols = np.flatnonzero(np.isin(col_group, sorted(bad_groups)))
    # start: the linear fit on the frictionless loads (bad groups at the model's values)
    c = model_c.copy()
    if fit_cols.size:
        Xf = X[:, fit_cols]
        norms = np.linalg.norm(Xf, axis=0)
        sol, *_ = np.linalg.lstsq(Xf / norms, y - X[:, fixed_cols] @ c[fixed_cols], rcond=None)
        c[fit_cols] = sol / norms
    # then Gauss-Newton on the converged loads: tau(c) = tau0 + T s(c)
    s, L = solve_scalars(c, s0)
    iterations = 1
    rel = float("inf")
    converged = not fit_cols.size
    while not converged:
        if iterations >= max_iter:
            raise ConvergenceError(
                f"friction identification did not converge: coefficient change "
                f"{rel:.3g} (relative) after {max_iter} refits (tolerance {tol:g})"
            )
        iterations += 1
        resid = tau_m.reshape(-1) - (m0 + np.einsum("naf,nf->na", T, s)).reshape(-1)
        J = jacobian(c, s, L)[:, fit_cols]
        norms = np.linalg.norm(J, axis=0)
        step, *_ = np.linalg.lstsq(J / norms, resid, rcond=None)
        dc = step / norms
        c[fit_cols] += dc
        fit_norm = np.linalg.norm(J @ c[fit_cols])
        rel = float(np.max(np.abs(dc) * norms) / max(fit_norm, 1e-300))
        s, L = solve_scalars(c, s)
        converged = rel <= tol

    keys = ID_LAWS[law]
    P = len(keys)
    if law == "coulomb_viscous":
        theta = c

        def jac_at(theta, s, L):
            return jacobian(theta, s, L)

    else:
        theta, s, L, nfev, jac_at = _fit_stribeck(
            model, tr, gnames, gmap, jidx, scal_group, bad_groups, c, s, L, radius, sg, rates, Bv,
            T, m0, tau_m, fixed_point, feedback, max_iter=max_iter,
        )  # fmt: skip
        iterations += nfev
    col_group = np.repeat(np.arange(ng), P)
    fit_cols = np.flatnonzero(~np.isin(col_group, sorted(bad_groups)))

    # statistics at the solution
    tau_fit = m0 + np.einsum("naf,nf->na", T, s)
    resid = (tau_m - tau_fit).reshape(-1)
    m_eq, p = resid.size, fit_cols.size
    dof = m_eq - p
    sigma2 = float(resid @ resid) / dof if dof > 0 else float("nan")
    std = np.full(P * ng, np.nan)
    condition = float("inf")
    if p:
        J = jac_at(theta, s, L)[:, fit_cols]
        norms = np.linalg.norm(J, axis=0)
        live = norms > 0
        std_fit = np.full(p, np.inf)
        if live.any():
            Js = J[:, live] / norms[live]
            _, sv, vt = np.linalg.svd(Js, full_matrices=False)
            condition = float(sv[0] / sv[-1]) if sv[-1] > 0 and live.all() else float("inf")
            # covariance of the scaled coefficients V diag(1/sv²) V^T; a direction the data
            # do not see (sv below rcond sv[0]) makes the coefficients in it undetermined
            weak = sv < rcond * sv[0]
            inv2 = np.where(weak, 0.0, 1.0 / np.where(weak, 1.0, sv) ** 2)
            var = sigma2 * (vt.T**2 @ inv2)
            blind = (np.abs(vt[weak]) > NULL_COMPONENT).any(axis=0)
            std_fit[live] = np.where(blind, np.inf, np.sqrt(var)) / norms[live]
        std[fit_cols] = std_fit
    rms = float(np.sqrt(np.mean(resid**2)))

    out = {}
    for g, name in enumerate(gnames):
        ok = g not in bad_groups
        reason = ""
        if not ok:
            with_g = [s for s in sets if name in s]
            if any(len(s) == 1 for s in with_g):
                reason = "not excited by the trajectory (its regressor columns are zero)"
            else:
                others = sorted({o for s in with_g for o in s} - {name})
                reason = "cannot be separated from " + ", ".join(others) + " on this trajectory"
        det = {}
        for i, key in enumerate(keys):
            k = P * g + i
            det[key] = bool(ok and np.isfinite(std[k]) and std[k] <= rel_std_max * abs(theta[k]))
        if ok and not all(det.values()):
            weak = [k for k, v in det.items() if not v]
            reason = (
                f"{' and '.join(weak)} weakly excited: standard error above "
                f"{rel_std_max:.0%} of the estimate"
            )
        entry = {"joints": gmap[name]}
        for i, key in enumerate(keys):
            entry[key] = float(theta[P * g + i]) if ok else None
        for i, key in enumerate(keys):
            entry[f"{key}_std"] = float(std[P * g + i]) if ok else None
        entry["identifiable"] = ok
        for key in keys:
            entry[f"{key}_determined"] = det[key]
        entry["reason"] = reason
        out[name] = entry
    return IdentificationResult(
        groups=out,
        residual_rms_N=rms,
        iterations=iterations,
        condition=condition,
        tau_fit=tau_fit,
        inseparable=tuple(tuple(s) for s in sets),
        dof=dof,
        joint_groups={n: name for name in gnames for n in gmap[name]},
        law=law,
        v_r=v_r,
    )


def _stribeck_start(theta0, good, Ls, terms, scal_group, base, rates, Bv, T, m0, tau_m):
    """Start of the Stribeck fit by variable projection at the loads Ls (N, nf) of the
    Coulomb-viscous fit: at fixed loads and fixed v_s the forces are linear in (mu_c, mu_s,
    mu_v) of every group, so each group's v_s is chosen on a log grid spanning its joints'
    rates (coordinate sweeps over the groups, a linear least-squares solve per grid point);
    mu >= 0 is restored by clipping (the bounded fit starts from there)."""
    P = 4
    mc0, ms0, _, E0, _, visc0 = terms(theta0)
    fixed = ~np.isin(scal_group, good)
    s_fixed = np.where(fixed, base * Ls * (mc0 + (ms0 - mc0) * E0) + visc0, 0.0)
    y = (tau_m - m0 - np.einsum("naf,nf->na", T, s_fixed)).reshape(-1)
    BL = base * Ls
    cols_of = {g: np.flatnonzero(scal_group == g) for g in good}
    visc = {
        g: np.einsum("naf,nf->na", T[:, :, c], Bv[:, c]).reshape(-1) for g, c in cols_of.items()
    }

    def columns(g, v_s):
        c = cols_of[g]
        E = np.exp(-((rates[:, c] / v_s) ** 2))
        a1 = np.einsum("naf,nf->na", T[:, :, c], BL[:, c] * (1.0 - E)).reshape(-1)
        a2 = np.einsum("naf,nf->na", T[:, :, c], BL[:, c] * E).reshape(-1)
        return [a1, a2, visc[g]]

    def solve(cols):
        """Linear fit (normal equations of the column-scaled regressor: a start only)."""
        X = np.column_stack([x for g in good for x in cols[g]])
        nrm = np.linalg.norm(X, axis=0)
        nrm[nrm == 0] = 1.0
        Xs = X / nrm
        sol = np.linalg.lstsq(Xs.T @ Xs, Xs.T @ y, rcond=None)[0]
        return sol / nrm, float(np.sum((y - Xs @ sol) ** 2))

    vs = {g: float(theta0[P * g + 2]) for g in good}
    cols = {g: columns(g, vs[g]) for g in good}
    grids = {}
    for g in good:
        r = np.abs(rates[:, cols_of[g]])
        r = r[r > 0]
        lo, hi = (float(r.min()), float(r.max())) if r.size else (vs[g], vs[g])
        grids[g] = np.geomspace(max(lo, V_S_MIN), max(hi, lo, V_S_MIN), 25)
    best, cost = solve(cols)
    for _ in range(2):
        for g in good:
            for v in grids[g]:
                trial = dict(cols)
                trial[g] = columns(g, v)
                sol, cst = solve(trial)
                if cst < cost:
                    cost, best, vs[g], cols = cst, sol, float(v), trial
    theta = theta0.copy()
    for i, g in enumerate(good):
        mu_c, mu_s, mu_v = best[3 * i : 3 * i + 3]
        theta[P * g : P * g + 4] = (max(mu_c, 1e-6), max(mu_s, 1e-6), vs[g], max(mu_v, 0.0))
    return theta


def _fit_stribeck(
    model, tr, gnames, gmap, jidx, scal_group, bad_groups, c_lin, s, L_lin, radius, sg, rates, Bv,
    T, m0, tau_m, fixed_point, feedback, *, max_iter,
):  # fmt: skip
    """The Stribeck fit of :func:`identify` (law "stribeck" or "lugre").

    theta (4 ng,) holds (mu_c, mu_s, v_s, mu_v) per group. The friction scalars at fixed loads
    are s = -r sgn (mu_c + (mu_s - mu_c) E) L - r² mu_v rate, E = exp(-(rate / v_s)²); the
    residual tau_measured - m0 - T s*(theta) uses the converged fixed point s* (loads from
    the fitted laws), its Jacobian the implicit-function feedback of the loads.

    Returns theta, s (N, nf), L (N, nj), the number of residual evaluations and
    ``jac(theta, s, L)`` -> d tau / d theta (N na, 4 ng).
    """
    from scipy.optimize import least_squares

    ng = len(gnames)
    N, nf = s.shape
    P = 4
    # model values: scalars outside every group, and groups the data cannot separate
    mc0, ms0, vs0, mv0 = (np.empty(nf) for _ in range(4))
    for f, k in enumerate(tr.s_joint):
        spec = model.joints[k].friction
        mu_s, v_s = _model_stribeck(spec)
        mc0[f], ms0[f], vs0[f], mv0[f] = (
            spec.mu_c,
            mu_s if mu_s is not None else spec.mu_c,
            v_s,
            spec.mu_v,
        )
    theta0 = np.empty(P * ng)
    for g, name in enumerate(gnames):
        spec = model.joints[jidx[gmap[name][0]]].friction
        mu_s, v_s = _model_stribeck(spec)
        if g in bad_groups:
            theta0[P * g : P * g + 4] = (spec.mu_c, mu_s if mu_s is not None else spec.mu_c, v_s,
                                         spec.mu_v)  # fmt: skip
        else:
            mu_c = max(float(c_lin[2 * g]), 1e-6)
            mu_v = max(float(c_lin[2 * g + 1]), 0.0)
            theta0[P * g : P * g + 4] = (mu_c, 1.2 * mu_c, v_s, mu_v)
    col_group = np.repeat(np.arange(ng), P)
    fit_cols = np.flatnonzero(~np.isin(col_group, sorted(bad_groups)))
    inside = scal_group >= 0
    base = -radius * sg  # (N, nf)

    def per_scalar(theta):
        mc, ms, vs, mv = mc0.copy(), ms0.copy(), vs0.copy(), mv0.copy()
        gi = scal_group[inside]
        mc[inside], ms[inside] = theta[P * gi], theta[P * gi + 1]
        vs[inside], mv[inside] = theta[P * gi + 2], theta[P * gi + 3]
        return mc, ms, vs, mv

    def terms(theta):
        mc, ms, vs, mv = per_scalar(theta)
        E = np.exp(-((rates / vs) ** 2))
        return mc, ms, vs, E, base * (mc + (ms - mc) * E), mv * Bv

    def jac_full(theta, s, L):
        mc, ms, vs, E, slope, _ = terms(theta)
        Ls = L[:, tr.s_joint]
        X0 = np.zeros((N, nf, P * ng))
        for g in range(ng):
            cols = np.flatnonzero(scal_group == g)
            bl = (base * Ls)[:, cols]
            e = E[:, cols]
            X0[:, cols, P * g] = bl * (1.0 - e)
            X0[:, cols, P * g + 1] = bl * e
            X0[:, cols, P * g + 2] = (
                bl * (ms - mc)[cols] * e * 2.0 * rates[:, cols] ** 2 / vs[cols] ** 3
            )
            X0[:, cols, P * g + 3] = Bv[:, cols]
        return feedback(slope, X0, s, L)

    state = {"x": None, "s": s, "L": None, "n": 0}

    def at(x):
        if state["x"] is None or not np.array_equal(x, state["x"]):
            theta = theta0.copy()
            theta[fit_cols] = x
            *_, slope, visc = terms(theta)
            state["s"], state["L"] = fixed_point(slope, visc, state["s"], theta)
            state["x"] = x.copy()
            state["n"] += 1
        return state["s"], state["L"]

    def fun(x):
        try:
            s, _ = at(x)
        except ConvergenceError:  # a trial step too far (loads diverge): reject it
            return np.full(tau_m.size, 1e30)
        return tau_m.reshape(-1) - (m0 + np.einsum("naf,nf->na", T, s)).reshape(-1)

    def jac(x):
        s, L = at(x)
        theta = theta0.copy()
        theta[fit_cols] = x
        return -jac_full(theta, s, L)[:, fit_cols]

    good = [g for g in range(ng) if g not in bad_groups]
    if good:
        theta0 = _stribeck_start(theta0, good, L_lin[:, tr.s_joint], terms, scal_group,
                                 base, rates, Bv, T, m0, tau_m)  # fmt: skip
    if fit_cols.size:
        lb = np.tile([0.0, 0.0, V_S_MIN, 0.0], ng)[fit_cols]
        ub = np.tile([MU_MAX, MU_MAX, np.inf, np.inf], ng)[fit_cols]
        x0 = np.clip(theta0[fit_cols], lb + 1e-12, ub * (1 - 1e-12))
        # parameter scales: the start's magnitudes (a Jacobian-based scale blows up the
        # weakly excited Stribeck terms); mu_v from its column when the start is 0
        j0 = np.linalg.norm(jac(x0), axis=0)
        scale = np.where(x0 > 1e-9, x0, 1.0 / np.maximum(j0, 1e-300))
        # trust-region reflective in chunks: a chunk that lowers the cost by less than
        # STALL (relative) ends the fit too (weakly excited terms at a bound or along a flat
        # valley make the step-size tests crawl; the cost has stopped changing)
        x, cost, used, budget = x0, None, 0, 50 * max_iter
        while True:
            sol = least_squares(
                fun, x, jac=jac, bounds=(lb, ub), method="trf", x_scale=scale,
                ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=min(CHUNK, budget - used),
            )  # fmt: skip
            used += sol.nfev
            stalled = cost is not None and cost - sol.cost <= STALL * cost
            x, cost = sol.x, sol.cost
            if sol.status != 0 or stalled:
                break
            if used >= budget:
                raise ConvergenceError(
                    f"friction identification (Stribeck fit) did not converge in {used} "
                    f"evaluations (max {budget}: 50 x max_iter); cost {sol.cost:.3g} N²"
                )
        theta = theta0.copy()
        theta[fit_cols] = sol.x
        s, L = at(sol.x)
    else:
        theta = theta0
        *_, slope, visc = terms(theta)
        s, L = fixed_point(slope, visc, s, theta)
    return theta, s, L, state["n"], jac_full


# ----------------------------------------------------------------------------- TOML output
def _source_text(model) -> str:
    src = model.source or ""
    if src.startswith("preset:"):
        name = src.split(":", 1)[1]
        return resources.files("pkmdyn.model.presets").joinpath(f"{name}.toml").read_text()
    path = Path(src)
    if not src or not path.is_file():
        raise ModelError(f"model '{model.name}': source text not available ({src or 'none'})")
    return path.read_text()


_NUM = r"[-+]?(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)(?:[eE][-+]?\d+)?"
_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\s\"]+?)\s*\]\]?\s*(?:#.*)?$", re.M)


def _rewrite_toml(text: str, coef: dict) -> str:
    """Replace the friction entries of each joint in the TOML ``text`` (layout kept).

    ``coef`` maps a joint name to (mu_c, mu_v), or to a dict of friction keys (``mu_c`` and
    ``mu_v`` required; ``law`` a string, ``mu_s``, ``v_s``, ``sigma0``, ``sigma1`` numbers).
    A joint's section runs from its ``[[joints]]`` header to the next header other than its
    own sub-tables (``[joints.friction]``, ``[joints.limits]``, ...); inside it, ``mu_c`` and
    ``mu_v`` only occur in the friction table. A key that is not there yet is added right
    after ``mu_v`` (``, key = value`` in an inline table, a new line in a sub-table).
    """
    data = tomllib.loads(text)
    heads = list(_HEADER.finditer(text))
    sections = []  # (start, end) of each [[joints]] section, in file order
    for i, h in enumerate(heads):
        if h.group(0).strip().startswith("[[") and h.group(1).strip() == "joints":
            end = len(text)
            for h2 in heads[i + 1 :]:
                name = h2.group(1).strip()
                if not name.startswith("joints."):
                    end = h2.start()
                    break
            sections.append((h.start(), end))
    joints = data.get("joints", [])
    if len(sections) != len(joints):
        raise ModelError("model TOML: could not locate every [[joints]] section")
    pieces, last = [], 0
    done = set()
    for (a, b), jd in zip(sections, joints, strict=True):
        name = jd.get("name")
        if name not in coef:
            continue
        seg = text[a:b]
        entry = coef[name]
        if not isinstance(entry, Mapping):
            entry = dict(zip(("mu_c", "mu_v"), entry, strict=True))
        for key in ("mu_c", "mu_v"):
            val = float(entry[key])
            seg, n = re.subn(rf"(\b{key}\s*=\s*){_NUM}", lambda m, v=val: m.group(1) + repr(v), seg)
            if n != 1:
                raise ModelError(f"model TOML: joint '{name}': found {n} '{key}' values, not 1")
        for key, val in entry.items():
            if key in ("mu_c", "mu_v"):
                continue
            lit = '"' + str(val) + '"' if isinstance(val, str) else repr(float(val))
            pat = rf'(\b{key}\s*=\s*)(?:"[^"\n]*"|{_NUM})'
            seg, n = re.subn(pat, lambda m, v=lit: m.group(1) + v, seg)
            if n > 1:
                raise ModelError(f"model TOML: joint '{name}': found {n} '{key}' values, not 1")
            if n == 0:  # add it after mu_v, in the same table
                m = re.search(rf"\bmu_v\s*=\s*{_NUM}", seg)
                line_start = seg.rfind("\n", 0, m.start()) + 1
                inline = "{" in seg[line_start : m.start()]
                sep = ", " if inline else "\n"
                seg = seg[: m.end()] + f"{sep}{key} = {lit}" + seg[m.end() :]
        pieces += [text[last:a], seg]
        last = b
        done.add(name)
    missing = sorted(set(coef) - done)
    if missing:
        raise ModelError(f"model TOML: no [[joints]] section for {', '.join(missing)}")
    return "".join(pieces) + text[last:]


def run_identify(
    model,
    traj,
    tau_measured,
    out,
    *,
    wrench_ext=None,
    groups="type",
    max_iter: int = 20,
    tol: float = 1e-10,
    rel_std_max: float = REL_STD_MAX,
    law: str = "coulomb_viscous",
    v_r: float | None = None,
) -> dict:
    """Identify the friction coefficients and write identification.json, identified.toml,
    identification.png and fit.csv (t, measured, fitted, residual per actuator [N]) into ``out``.

    Parameters
    ----------
    model : Model
    traj : Trajectory
        The measured motion.
    tau_measured : ndarray (N, na)
        Measured actuator forces [N] at ``traj.t``.
    out : Path
        Output folder (existing).
    wrench_ext : ndarray (6,) or (N, 6), optional
        External wrench on the load body [N, N·m] (default: the model's).
    groups : str or dict
        See :func:`identify`.
    max_iter, tol, rel_std_max, law, v_r
        See :func:`identify` (``law`` "coulomb_viscous", "stribeck" or "lugre"; ``v_r``
        [m/s or rad/s] the tanh sign's speed, None for the exact sign).

    Returns
    -------
    dict
        :meth:`IdentificationResult.to_json`.
    """
    from ..io import dumps_json, write_table
    from ..report.identify_figures import plot_identification
    from ..table import Table

    out = Path(out)
    if wrench_ext is None:
        wrench_ext = model.wrench_ext
    res = identify(
        model,
        traj,
        tau_measured,
        wrench_ext=wrench_ext,
        groups=groups,
        max_iter=max_iter,
        tol=tol,
        rel_std_max=rel_std_max,
        law=law,
        v_r=v_r,
    )
    summary = res.to_json()
    (out / "identification.json").write_text(dumps_json(summary, "identification") + "\n")
    (out / "identified.toml").write_text(res.identified_model_toml(model))
    plot_identification(
        traj.t,
        tau_measured,
        res.tau_fit,
        out / "identification.png",
        actuators=model.actuators,
        title=f"{model.name}: measured and fitted actuator forces",
    )
    tb = Table()
    tb.add("t", traj.t, "s", "time")
    for i, a in enumerate(model.actuators):
        tb.add(f"tau{i + 1}_measured", tau_measured[:, i], "N", f"measured force of {a}")
        tb.add(f"tau{i + 1}_fit", res.tau_fit[:, i], "N", f"fitted model force of {a}")
        tb.add(
            f"tau{i + 1}_residual",
            tau_measured[:, i] - res.tau_fit[:, i],
            "N",
            f"measured - fitted force of {a}",
        )
    write_table(out / "fit.csv", tb)
    return summary
