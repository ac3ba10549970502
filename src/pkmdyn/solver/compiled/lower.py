"""Lower a frozen model once into flat float and int arrays for the compiled kernels.

Everything the per-sample kernel needs (topology, incidence, stacked inertias, joint data,
friction-law kinds and parameters) becomes a handful of contiguous arrays; nothing of the
Python model is touched afterwards. Laws or options the kernel does not implement raise
:class:`~pkmdyn.errors.InputError` naming the joint and pointing to ``backend="numpy"``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...errors import InputError, ModelError
from ..friction import CoulombViscous, FrictionLaw, LawBank, Stribeck, laws_from_model
from ..options import SolverOptions

__all__ = ["LAW_COULOMB_VISCOUS", "LAW_STRIBECK", "Lowered", "lower"]

#: law kind codes of the kernel (column 0 of ``Lowered.law``)
LAW_COULOMB_VISCOUS = 0
LAW_STRIBECK = 1
#: columns of ``Lowered.law``: kind, radius, mu_c, mu_v, mu_s, v_s, v_r (0 = exact sign), eps
LAW_COLUMNS = ("kind", "radius", "mu_c", "mu_v", "mu_s", "v_s", "v_r", "eps")


@dataclass(frozen=True, eq=False)
class Lowered:
    """A model as flat arrays (read-only by convention), built once by :func:`lower`.

    Attributes
    ----------
    dims : ndarray (8,) int
        nb, nj, nl (cut unknowns), nf (friction scalars), nfree, na, load body (-1: none),
        float workspace size.
    joint_i : ndarray (nj, 4 + nl) int
        parent (ground = nb), child, is_tree (0/1), the number n of cut multipliers with a
        nonzero ``coef`` on the joint, then those multipliers' indices in increasing order (n
        of them; the rest -1).
    centre_local : ndarray (nj, 3)
        Joint centre in the parent frame [m].
    sub : ndarray (nj, nb)
        Sub-tree membership of the tree joints (0 rows for cut joints).
    coef : ndarray (nj, nl)
        Cut multiplier l -> joint wrench coefficient (own column 1, tree joints -kappa).
    kappa : ndarray (nj, nj)
        Incidence of cut joints on tree sub-trees.
    free_i : ndarray (nfree, 4) int
        joint, owner body (ground = nb), rotation flag, actuator index (-1: none).
    free_local : ndarray (nfree, 3)
        Unit free axis in the owner frame.
    fric_i : ndarray (nf, 5 + 2 nfree) int
        joint, owner, rotation flag, isotropic flag, then the number n of free directions k
        on which the scalar's unit wrench has a nonzero coefficient (its own tree joint's,
        and for a cut joint those of the tree joints above it with kappa != 0) and can do
        work (not a moment on a sliding direction, whose twist . wrench is exactly 0), those
        k in increasing order (n of them, then -1), and from column 5 + nfree each one's row
        among the non-actuated free directions (-1 for an actuated one, and after the n).
    fric_local : ndarray (nf, 3)
        Unit friction axis in the owner frame.
    law : ndarray (nf, 8)
        Per friction scalar: :data:`LAW_COLUMNS`.
    cut_i : ndarray (nl, 2) int
        joint, force flag.
    cut_local : ndarray (nl, 3)
        Base-frame unit vector of each cut column.
    body : ndarray (nb, 13)
        mass [kg], COM in the body frame (3) [m], inertia about the COM in the body frame (9)
        [kg·m²].
    gravity : ndarray (3,)
        [m/s²], base frame.
    opts : ndarray (8,)
        atol_tau [N], rtol, max_iter, eps [m/s or rad/s], engineering_tol [N], newton (0/1),
        singularity threshold on the 1-norm condition number, spare.
    """

    dims: np.ndarray
    joint_i: np.ndarray
    centre_local: np.ndarray
    sub: np.ndarray
    coef: np.ndarray
    kappa: np.ndarray
    free_i: np.ndarray
    free_local: np.ndarray
    fric_i: np.ndarray
    fric_local: np.ndarray
    law: np.ndarray
    cut_i: np.ndarray
    cut_local: np.ndarray
    body: np.ndarray
    gravity: np.ndarray
    opts: np.ndarray

    @property
    def nb(self) -> int:
        return int(self.dims[0])

    @property
    def nj(self) -> int:
        return int(self.dims[1])

    @property
    def na(self) -> int:
        return int(self.dims[5])

    @property
    def nf(self) -> int:
        return int(self.dims[3])

    def args(self) -> tuple:
        """The arrays in the order the kernels take them."""
        return (
            self.dims,
            self.joint_i,
            self.centre_local,
            self.sub,
            self.coef,
            self.kappa,
            self.free_i,
            self.free_local,
            self.fric_i,
            self.fric_local,
            self.law,
            self.cut_i,
            self.cut_local,
            self.body,
            self.gravity,
            self.opts,
        )

    @property
    def nbytes(self) -> int:
        """Bytes held by the lowered arrays."""
        return int(sum(a.nbytes for a in self.args()))


def workspace_size(nb: int, nj: int, nl: int, nf: int, nfree: int, na: int) -> int:
    """Float64 workspace entries of one sample (must match the kernel's carving)."""
    return (
        nb * 6  # R0
        + nb * 3  # com
        + nj * 3 * 3  # centre, w_rel, v_rel
        + nf * 3  # s_dir
        + nf * 3  # rates, slope, offset
        + nfree * 6  # twist
        + 6 * nl  # C_O
        + nj * 6 * 2  # Wc, W0
        + nfree * nl  # E
        + nl * nl * 2  # A, Ainv
        + nfree  # E0
        + nl * 2  # lam0, lam_s
        + na * 3  # tau0, tau_s, mon_old
        + nf * 2  # s, s_new
        + nj * 6 * 2  # fj, g
        + nfree  # e
        + nj * 3  # F (forces of the current iterate)
        + nj  # load
        + nj * 3 * nf  # G (Newton)
        + nf * nf  # Newton jacobian
        + nf * 2  # Newton rhs, pivots
        + nj * 6  # X (friction part of the wrenches)
        + na * nf  # T (friction scalars -> actuator forces)
        + nl * nf  # Lam (friction scalars -> multipliers)
        + nf * (nj + 1) * 3  # direct joint-force terms of the friction scalars
        + 16
    )


def _law_row(joint, law: FrictionLaw, eps_default: float) -> list[float]:
    if type(law) is CoulombViscous:
        kind, mu_s, v_s = LAW_COULOMB_VISCOUS, 0.0, 1.0
    elif type(law) is Stribeck:
        kind, mu_s, v_s = LAW_STRIBECK, float(law.mu_s), float(law.v_s)
    else:
        raise InputError(
            f"joint '{joint.name}': friction law {type(law).__name__} is not supported by the "
            "numba backend (coulomb_viscous, stribeck); use backend='numpy'"
        )
    for name in ("radius", "mu_c", "mu_v", "mu_s", "v_s"):
        if np.ndim(getattr(law, name, 0.0)) != 0:
            raise InputError(f"joint '{joint.name}': law parameter {name} must be a scalar")
    v_r = 0.0 if law.v_r is None else float(law.v_r)
    if law.v_r is not None and not v_r > 0:
        raise InputError(f"joint '{joint.name}': friction law v_r must be > 0, got {law.v_r}")
    return [
        float(kind),
        float(law.radius),
        float(law.mu_c),
        float(law.mu_v),
        mu_s,
        v_s,
        v_r,
        float(law.eps),
    ]


def lower(model, options: SolverOptions | None = None, laws=None) -> Lowered:
    """The model (and solver options, friction laws) as flat arrays for the kernels.

    Parameters
    ----------
    model : Model
    options : SolverOptions, optional
        Tolerances (``atol_tau`` [N], ``rtol``, ``max_iter``, ``eps``, ``engineering_tol``,
        ``newton``); the kernel always uses the spanning-tree method, which solves the same
        equations as ``method="full"``.
    laws : dict joint name -> FrictionLaw, or LawBank, optional
        Default: the model's own laws (``laws_from_model(model, eps=options.eps)``).

    Raises
    ------
    ModelError
        The tree method cannot solve the model (topology problem).
    InputError
        A friction law or option the kernel does not implement (use ``backend="numpy"``).
    """
    opt = options if options is not None else SolverOptions()
    tr = model.topology
    if tr.problem:
        raise ModelError(f"model '{model.name}': {tr.problem} (numba backend: tree method only)")
    nb, nj, nl, nf, na = tr.nb, tr.nj, tr.c_joint.size, tr.s_joint.size, tr.n_act
    nfree = tr.f_joint.size
    if isinstance(laws, LawBank):
        laws = laws.laws
    if laws is None:
        laws = laws_from_model(model, eps=opt.eps)
    unknown = sorted(set(laws) - set(model.joint_names))
    if unknown:
        raise ModelError(f"model '{model.name}': friction laws for unknown joints {unknown}")
    for j in model.joints:
        spec = j.friction
        if spec is not None and j.type == "prismatic" and j.name in laws:
            if spec.load != "whole" or spec.moment_spacing:
                raise InputError(
                    f"joint '{j.name}': friction load '{spec.load}'"
                    + (" with moment_spacing" if spec.moment_spacing else "")
                    + " is not supported by the numba backend (whole force only); "
                    "use backend='numpy'"
                )
    law = np.zeros((nf, len(LAW_COLUMNS)))
    law[:, 0] = -1.0  # no law: the scalar stays zero
    for f, k in enumerate(tr.s_joint):
        j = model.joints[k]
        if j.name in laws:
            law[f] = _law_row(j, laws[j.name], opt.eps)
    load_body = model.body_index(model.load_body) if model.load_body else -1
    ws = workspace_size(nb, nj, nl, nf, nfree, na)
    dims = np.array([nb, nj, nl, nf, nfree, na, load_body, ws], dtype=np.int64)
    body = np.zeros((nb, 13))
    for b, bd in enumerate(model.bodies):
        body[b, 0] = bd.mass
        body[b, 1:4] = bd.com
        body[b, 4:13] = np.asarray(bd.inertia, float).reshape(9)
    opts = np.array(
        [
            opt.atol_tau,
            opt.rtol,
            float(opt.max_iter),
            opt.eps,
            opt.engineering_tol,
            0.0,  # Newton off by default in inverse dynamics (substitution mirrors numpy)
            1e13,
            0.0,
        ]
    )

    def c(a, dtype=float):
        return np.ascontiguousarray(np.asarray(a, dtype=dtype))

    coef = (np.eye(nj)[:, tr.c_joint] - tr.kappa[:, tr.c_joint]).reshape(nj, nl)
    fric_free = _friction_free_lists(tr, nf, nfree)
    nz = np.full((nj, 1 + nl), -1, np.int64)
    for j in range(nj):
        ms = np.flatnonzero(coef[j])
        nz[j, 0] = ms.size
        nz[j, 1 : 1 + ms.size] = ms
    return Lowered(
        dims=dims,
        joint_i=c(np.column_stack([tr.parent, tr.child, tr.is_tree.astype(int), nz]), np.int64),
        centre_local=c(tr.centre_local),
        sub=c(tr.sub),
        coef=c(coef),
        kappa=c(tr.kappa),
        free_i=c(
            np.column_stack([tr.f_joint, tr.f_owner, tr.f_rot.astype(int), tr.f_act]).reshape(
                nfree, 4
            ),
            np.int64,
        ),
        free_local=c(np.asarray(tr.f_local).reshape(nfree, 3)),
        fric_i=c(
            np.column_stack(
                [
                    np.column_stack(
                        [tr.s_joint, tr.s_owner, tr.s_rot.astype(int), tr.s_iso.astype(int)]
                    ).reshape(nf, 4),
                    fric_free,
                ]
            ),
            np.int64,
        ),
        fric_local=c(np.asarray(tr.s_local).reshape(nf, 3)),
        law=c(law),
        cut_i=c(np.column_stack([tr.c_joint, tr.c_force.astype(int)]).reshape(nl, 2), np.int64),
        cut_local=c(np.asarray(tr.c_local).reshape(nl, 3)),
        body=c(body),
        gravity=c(model.gravity),
        opts=opts,
    )


def friction_incidence(is_tree, kappa, s_joint) -> tuple[np.ndarray, np.ndarray]:
    """How each friction scalar's unit wrench enters the joints (the spanning-tree elimination
    of :class:`~pkmdyn.solver.tree.TreeLinear`): a cut joint carries its own friction, a tree
    joint minus that of the cut joints below it (kappa).

    Returns
    -------
    cmat : ndarray (nj, nf)
        Scalar f -> its coefficient in joint j's free-direction equations, (g_sel - I) s_sel:
        -1 on its own tree joint, -kappa[j, jf] on the tree joints above its cut joint.
    gsel : ndarray (nj, nf)
        Scalar f -> its part of joint j's whole wrench, g_sel s_sel.
    """
    is_tree = np.asarray(is_tree, bool)
    nj, nf = is_tree.size, len(s_joint)
    cut, tre = np.flatnonzero(~is_tree), np.flatnonzero(is_tree)
    g_sel = np.zeros((nj, nj))
    g_sel[cut, cut] = 1.0
    g_sel[np.ix_(tre, cut)] = -np.asarray(kappa)[np.ix_(tre, cut)]
    s_sel = np.zeros((nj, nf))
    s_sel[np.asarray(s_joint, int), np.arange(nf)] = 1.0
    return (
        np.ascontiguousarray((g_sel - np.eye(nj)) @ s_sel),
        np.ascontiguousarray(g_sel @ s_sel),
    )


def _friction_free_lists(tr, nf: int, nfree: int) -> np.ndarray:
    """Columns 4: of ``fric_i`` (see :class:`Lowered`): for each friction scalar the free
    directions k whose joint's equations its unit wrench enters (``cmat`` of
    :func:`friction_incidence` nonzero) and on which a moment can do work, and their rows among
    the non-actuated free directions."""
    cmat, _ = friction_incidence(tr.is_tree, tr.kappa, tr.s_joint)
    out = np.full((nf, 1 + 2 * nfree), -1, np.int64)
    f_joint = np.asarray(tr.f_joint, int).reshape(nfree)
    f_act = np.asarray(tr.f_act, int).reshape(nfree)
    f_rot = np.asarray(tr.f_rot, bool).reshape(nfree)
    row = np.cumsum(f_act < 0) - 1
    for f in range(nf):
        ks = np.flatnonzero((cmat[f_joint, f] != 0.0) & (f_rot | (not tr.s_rot[f])))
        out[f, 0] = ks.size
        out[f, 1 : 1 + ks.size] = ks
        out[f, 1 + nfree : 1 + nfree + ks.size] = np.where(f_act[ks] < 0, row[ks], -1)
    return out


def with_newton(low: Lowered, newton: bool) -> Lowered:
    """A copy of ``low`` with the friction loop's Newton flag set."""
    opts = low.opts.copy()
    opts[5] = 1.0 if newton else 0.0
    return Lowered(**{**low.__dict__, "opts": opts})


#: entries of the int blob's header (after ``dims``): forward extras present (0/1), float offset
#: of the mechanism's geometry, its rows and columns, int offset of its index array, its length,
#: the kinematics kernel's kind and nq (read by the prepared calls)
PACK_HEADER = 16
FLOAT_FIELDS = (
    "centre_local", "sub", "coef", "kappa", "free_local", "fric_local", "law", "cut_local",
    "body", "gravity", "opts",
)  # fmt: skip
INT_FIELDS = ("joint_i", "free_i", "fric_i", "cut_i")


def pack(low: Lowered, fd_extra=None, kin=None, kind=-1, nq=0) -> tuple[np.ndarray, np.ndarray]:
    """The lowered model in two contiguous blobs, so that one call passes 2 arrays, not ~20.

    Parameters
    ----------
    low : Lowered
    fd_extra : (cmat, gsel, fopts), optional
        The forward kernel's arrays (:func:`~.forward.forward_arrays`).
    kin : (geo float (r, c), idx int (n,)), optional
        A mechanism kinematics kernel's parameters.
    kind, nq : int, optional
        That kernel's kind and the number of coordinates, kept in the header (entries 14, 15).

    Returns
    -------
    fb : ndarray float64
        The float arrays of :data:`FLOAT_FIELDS` (row-major, in order), then cmat, gsel, fopts,
        then geo.
    ib : ndarray int64
        ``dims`` (8), the header (:data:`PACK_HEADER`), the int arrays of :data:`INT_FIELDS`,
        then idx. The kernels' ``unpack*`` functions recover views from ``dims``.
    """
    fl = [np.ravel(getattr(low, n)) for n in FLOAT_FIELDS]
    has_fd = fd_extra is not None
    if has_fd:
        fl += [np.ravel(x) for x in fd_extra]
    off_geo = int(sum(x.size for x in fl))
    geo_rc = (0, 0)
    if kin is not None:
        geo = np.asarray(kin[0], float)
        geo_rc = geo.shape
        fl.append(geo.ravel())
    il = [np.ravel(getattr(low, n)) for n in INT_FIELDS]
    off_idx = PACK_HEADER + int(sum(x.size for x in il))
    n_idx = 0
    if kin is not None:
        idx = np.asarray(kin[1], np.int64).ravel()
        n_idx = idx.size
        il.append(idx)
    head = np.array(
        [*low.dims, int(has_fd), off_geo, geo_rc[0], geo_rc[1], off_idx, n_idx, kind, nq],
        dtype=np.int64,
    )
    fb = np.ascontiguousarray(np.concatenate(fl), dtype=np.float64)
    ib = np.ascontiguousarray(np.concatenate([head, *il]), dtype=np.int64)
    return fb, ib
