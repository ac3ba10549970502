"""Numba kernel of the friction-converged forward dynamics, one sample at a time.

The same equations as :func:`pkmdyn.solver.solve_forward` with the spanning-tree elimination
(:class:`pkmdyn.solver.tree.TreeLinear` with ``tau_known`` and ``K``): the actuator forces are
known, the unknowns are the cut-joint multipliers and the generalised accelerations qdd; each
body's inertial wrench is ``K_b qdd`` plus its value at qdd = 0. The multipliers and qdd are
affine in the friction scalars s (X = X0 + Xs s, built once per sample; the joint forces follow
from X, and Newton's matrix from the loads' gradients through Xs), and the friction fixed point
s = law(|F(s)|, rates) is solved by Newton's method (default, as the numpy path) or
substitution with the numpy path's stopping rule on qdd. All quantities SI, base frame;
wrenches (F; M).

Arguments: the arrays of :meth:`pkmdyn.solver.compiled.lower.Lowered.args`, then those of
:func:`forward_arrays` (friction incidence and options), one sample's body motion at
(q, qd, qdd = 0) (R (nb, 3, 3), r, v, a, w, wd (nb, 3)), its COM Jacobians ``Jcom``
(nb, 6, nq) (qd -> COM velocity [m/s], angular velocity [rad/s]), the actuator forces tau (na,)
[N], the external wrench (6,) on the load body at its origin [N, N·m], the friction scalars
``s`` (nf,) (in: warm start, out: solution), a float workspace (:func:`forward_workspace_size`)
and the outputs qdd (nq,) and ``info`` = (solves, status) with status 0 ok, 1 singular system,
2 friction not converged.
"""

from __future__ import annotations

import math

import numpy as np

from ..._jit import njit, prange, view
from ..._linalg import invert, lu_factor, lu_solve
from ...errors import ModelError
from .kernels import _law_pair, _Rget, _vget
from .lower import friction_incidence

__all__ = [
    "forward_arrays",
    "forward_batch",
    "forward_sample",
    "forward_workspace_size",
    "jcom_column",
]

STATUS_OK = 0
STATUS_SINGULAR = 1
STATUS_NOT_CONVERGED = 2


def forward_workspace_size(dims) -> int:
    """Float64 workspace entries of one forward sample (must match the kernel's carving)."""
    nb, nj, nl, nf, nfree, na = (int(x) for x in dims[:6])
    nu = nl + na
    nq = na
    return (
        nb * 6  # R0
        + nb * 3  # com
        + nj * 9  # centre, w_rel, v_rel
        + nf * 6  # s_dir, rates, slope, offset
        + nfree * 6  # twist
        + 6 * nl  # C_O
        + nj * 6  # Wc
        + nb * 6 * nq  # KO
        + nj * 6 * nq  # WX
        + nfree * nu * 2  # E, Einv
        + nfree  # E0
        + nu  # X0
        + nj * 3  # F0
        + nf * 6  # fO
        + nfree * nf  # A
        + nu * nf  # Xs
        + nf + nq + nu  # h (a row of the Newton matrix), its qdd part, Xs s
        + nj * 3  # F
        + nj  # load
        + nf * 3  # s_new, rhs, dphi
        + nf * nf  # jac
        + na * 2  # mon, mon_new
        + nu  # pivots
        + 1  # 1.0 while jac holds a factorisation kept for the next call (fopts[6])
        + nf * nf  # V: the load gradients, one row per friction joint
        + nf * 4 + nj  # slot, friction joints, slopes of the factorisation, t; joint -> slot
        + 16
    )


def forward_arrays(
    low, options, *, keep: bool = False
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Extra arrays of the forward kernel from a :class:`Lowered` model and SolverOptions;
    ``keep``: each call starts from the last call's Newton factorisation (a plant's next step).

    Returns
    -------
    cmat : ndarray (nj, nf)
        Friction scalar -> its contribution to the free-direction equations of joint j
        ((g_sel - I) s_sel of :class:`~pkmdyn.solver.tree.TreeLinear`).
    gsel : ndarray (nj, nf)
        Friction scalar -> its part of joint j's whole wrench (g_sel s_sel).
    fopts : ndarray (8,)
        atol_qdd [units of q/s²], rtol [-], max_iter, newton (0/1), singularity threshold on the
        1-norm condition number, eps [m/s or rad/s], keep (0/1), spare.

    Raises
    ------
    ModelError
        The model's free directions are not one per unknown (cut multipliers + accelerations).
    """
    nl, nfree, na = (int(low.dims[i]) for i in (2, 4, 5))
    if nfree != nl + na:
        raise ModelError(
            f"forward dynamics needs one free direction per unknown: {nfree} free directions, "
            f"{nl} cut multipliers + {na} accelerations"
        )
    cmat, gsel = friction_incidence(low.joint_i[:, 2] != 0, low.kappa, low.fric_i[:, 0])
    fopts = np.array(
        [
            options.atol_qdd,
            options.rtol,
            float(options.max_iter),
            1.0 if options.newton else 0.0,
            1e13,
            options.eps,
            1.0 if keep else 0.0,
            0.0,
        ]
    )
    return cmat, gsel, fopts


#: a kept Newton factorisation is refreshed when a step is not this many times smaller than the
#: one before (the contraction of the chord steps), or after CHORD_MAX chord steps in a row
CHORD_RATE = 0.1
CHORD_MAX = 3


@njit(cache=True, error_model="numpy")
def forward_sample(
    dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
    law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts,
    Rm, r, v, a, w, wd, Jcom, tau, wext, has_ext, friction, s, wk, qdd_out, info,
):  # fmt: skip
    """Generalised accelerations qdd_out (nq,) of one sample from the actuator forces tau;
    friction scalars s (nf,) in (warm start) and out; info = (solves, status)."""
    nb, nj, nl, nf, nfree, na, load_body = (
        dims[0], dims[1], dims[2], dims[3], dims[4], dims[5], dims[6]
    )  # fmt: skip
    nq = na
    nu = nl + na
    atol, rtol, max_iter = fopts[0], fopts[1], int(fopts[2])
    newton = fopts[3] != 0.0
    cond_max = fopts[4]
    eps = fopts[5]
    # ---- carve the workspace (see forward_workspace_size)
    o = 0
    R0 = view(wk, o, (nb, 6))
    o += nb * 6
    com = view(wk, o, (nb, 3))
    o += nb * 3
    centre = view(wk, o, (nj, 3))
    o += nj * 3
    w_rel = view(wk, o, (nj, 3))
    o += nj * 3
    v_rel = view(wk, o, (nj, 3))
    o += nj * 3
    s_dir = view(wk, o, (nf, 3))
    o += nf * 3
    rates = wk[o : o + nf]
    o += nf
    slope = wk[o : o + nf]
    o += nf
    offset = wk[o : o + nf]
    o += nf
    twist = view(wk, o, (nfree, 6))
    o += nfree * 6
    C_O = view(wk, o, (6, nl))
    o += 6 * nl
    Wc = view(wk, o, (nj, 6))
    o += nj * 6
    KO = view(wk, o, (nb, 6, nq))
    o += nb * 6 * nq
    WX = view(wk, o, (nj, 6, nq))
    o += nj * 6 * nq
    E = view(wk, o, (nfree, nu))
    o += nfree * nu
    Einv = view(wk, o, (nu, nfree))
    o += nfree * nu
    E0 = wk[o : o + nfree]
    o += nfree
    X0 = wk[o : o + nu]
    o += nu
    F0 = view(wk, o, (nj, 3))
    o += nj * 3
    fO = view(wk, o, (nf, 6))
    o += nf * 6
    Am = view(wk, o, (nfree, nf))
    o += nfree * nf
    Xs = view(wk, o, (nu, nf))
    o += nu * nf
    h = wk[o : o + nf]
    o += nf
    hq = wk[o : o + nq]
    o += nq
    Xsol = wk[o : o + nu]
    o += nu
    F = view(wk, o, (nj, 3))
    o += nj * 3
    load = wk[o : o + nj]
    o += nj
    s_new = wk[o : o + nf]
    o += nf
    rhs = wk[o : o + nf]
    o += nf
    jpiv = wk[o : o + nf]  # pivots of the factorised Newton matrix
    o += nf
    jac = view(wk, o, (nf, nf))
    o += nf * nf
    mon = wk[o : o + na]
    o += na
    o += na  # spare
    piv = wk[o : o + nu]
    o += nu
    kept = wk[o : o + 1]
    o += 1
    V = view(wk, o, (nf, nf))
    o += nf * nf
    # each scalar's slot among the friction joints, those joints, the slopes of the kept
    # factorisation, scratch; then each joint's slot
    per_f = view(wk, o, (4, nf))
    slot, jlist, uslope, t = per_f[0], per_f[1], per_f[2], per_f[3]
    o += 4 * nf
    jmap = wk[o : o + nj]
    o += nj
    info[0] = 1
    info[1] = STATUS_OK

    # ---- body wrenches at qdd = 0 (inertial - applied, referred to O) and K_b at O
    g0, g1, g2 = gravity[0], gravity[1], gravity[2]
    for b in range(nb):
        m = body[b, 0]
        c0, c1, c2 = body[b, 1], body[b, 2], body[b, 3]
        rho0 = Rm[b, 0, 0] * c0 + Rm[b, 0, 1] * c1 + Rm[b, 0, 2] * c2
        rho1 = Rm[b, 1, 0] * c0 + Rm[b, 1, 1] * c1 + Rm[b, 1, 2] * c2
        rho2 = Rm[b, 2, 0] * c0 + Rm[b, 2, 1] * c1 + Rm[b, 2, 2] * c2
        x0, x1, x2 = r[b, 0] + rho0, r[b, 1] + rho1, r[b, 2] + rho2
        com[b, 0], com[b, 1], com[b, 2] = x0, x1, x2
        w0, w1, w2 = w[b, 0], w[b, 1], w[b, 2]
        d0, d1, d2 = wd[b, 0], wd[b, 1], wd[b, 2]
        p0 = w1 * rho2 - w2 * rho1
        p1 = w2 * rho0 - w0 * rho2
        p2 = w0 * rho1 - w1 * rho0
        acc0 = a[b, 0] + (d1 * rho2 - d2 * rho1) + (w1 * p2 - w2 * p1)
        acc1 = a[b, 1] + (d2 * rho0 - d0 * rho2) + (w2 * p0 - w0 * p2)
        acc2 = a[b, 2] + (d0 * rho1 - d1 * rho0) + (w0 * p1 - w1 * p0)
        tw0 = Rm[b, 0, 0] * w0 + Rm[b, 1, 0] * w1 + Rm[b, 2, 0] * w2
        tw1 = Rm[b, 0, 1] * w0 + Rm[b, 1, 1] * w1 + Rm[b, 2, 1] * w2
        tw2 = Rm[b, 0, 2] * w0 + Rm[b, 1, 2] * w1 + Rm[b, 2, 2] * w2
        td0 = Rm[b, 0, 0] * d0 + Rm[b, 1, 0] * d1 + Rm[b, 2, 0] * d2
        td1 = Rm[b, 0, 1] * d0 + Rm[b, 1, 1] * d1 + Rm[b, 2, 1] * d2
        td2 = Rm[b, 0, 2] * d0 + Rm[b, 1, 2] * d1 + Rm[b, 2, 2] * d2
        uw0 = body[b, 4] * tw0 + body[b, 5] * tw1 + body[b, 6] * tw2
        uw1 = body[b, 7] * tw0 + body[b, 8] * tw1 + body[b, 9] * tw2
        uw2 = body[b, 10] * tw0 + body[b, 11] * tw1 + body[b, 12] * tw2
        ud0 = body[b, 4] * td0 + body[b, 5] * td1 + body[b, 6] * td2
        ud1 = body[b, 7] * td0 + body[b, 8] * td1 + body[b, 9] * td2
        ud2 = body[b, 10] * td0 + body[b, 11] * td1 + body[b, 12] * td2
        Iw0 = Rm[b, 0, 0] * uw0 + Rm[b, 0, 1] * uw1 + Rm[b, 0, 2] * uw2
        Iw1 = Rm[b, 1, 0] * uw0 + Rm[b, 1, 1] * uw1 + Rm[b, 1, 2] * uw2
        Iw2 = Rm[b, 2, 0] * uw0 + Rm[b, 2, 1] * uw1 + Rm[b, 2, 2] * uw2
        Id0 = Rm[b, 0, 0] * ud0 + Rm[b, 0, 1] * ud1 + Rm[b, 0, 2] * ud2
        Id1 = Rm[b, 1, 0] * ud0 + Rm[b, 1, 1] * ud1 + Rm[b, 1, 2] * ud2
        Id2 = Rm[b, 2, 0] * ud0 + Rm[b, 2, 1] * ud1 + Rm[b, 2, 2] * ud2
        F0_ = m * acc0 - m * g0
        F1_ = m * acc1 - m * g1
        F2_ = m * acc2 - m * g2
        M0_ = Id0 + (w1 * Iw2 - w2 * Iw1)
        M1_ = Id1 + (w2 * Iw0 - w0 * Iw2)
        M2_ = Id2 + (w0 * Iw1 - w1 * Iw0)
        if has_ext and b == load_body:
            fe0, fe1, fe2 = wext[0], wext[1], wext[2]
            q0, q1, q2 = r[b, 0] - x0, r[b, 1] - x1, r[b, 2] - x2
            F0_ -= fe0
            F1_ -= fe1
            F2_ -= fe2
            M0_ -= wext[3] + (q1 * fe2 - q2 * fe1)
            M1_ -= wext[4] + (q2 * fe0 - q0 * fe2)
            M2_ -= wext[5] + (q0 * fe1 - q1 * fe0)
        R0[b, 0], R0[b, 1], R0[b, 2] = F0_, F1_, F2_
        R0[b, 3] = M0_ + (x1 * F2_ - x2 * F1_)
        R0[b, 4] = M1_ + (x2 * F0_ - x0 * F2_)
        R0[b, 5] = M2_ + (x0 * F1_ - x1 * F0_)
        # K_b qdd: (m Jv, R I R^T Jw) about the COM, then referred to O
        for i in range(nq):
            kf0, kf1, kf2 = m * Jcom[b, 0, i], m * Jcom[b, 1, i], m * Jcom[b, 2, i]
            j0, j1, j2 = Jcom[b, 3, i], Jcom[b, 4, i], Jcom[b, 5, i]
            t0 = Rm[b, 0, 0] * j0 + Rm[b, 1, 0] * j1 + Rm[b, 2, 0] * j2
            t1 = Rm[b, 0, 1] * j0 + Rm[b, 1, 1] * j1 + Rm[b, 2, 1] * j2
            t2 = Rm[b, 0, 2] * j0 + Rm[b, 1, 2] * j1 + Rm[b, 2, 2] * j2
            u0 = body[b, 4] * t0 + body[b, 5] * t1 + body[b, 6] * t2
            u1 = body[b, 7] * t0 + body[b, 8] * t1 + body[b, 9] * t2
            u2 = body[b, 10] * t0 + body[b, 11] * t1 + body[b, 12] * t2
            km0 = Rm[b, 0, 0] * u0 + Rm[b, 0, 1] * u1 + Rm[b, 0, 2] * u2
            km1 = Rm[b, 1, 0] * u0 + Rm[b, 1, 1] * u1 + Rm[b, 1, 2] * u2
            km2 = Rm[b, 2, 0] * u0 + Rm[b, 2, 1] * u1 + Rm[b, 2, 2] * u2
            KO[b, 0, i], KO[b, 1, i], KO[b, 2, i] = kf0, kf1, kf2
            KO[b, 3, i] = km0 + (x1 * kf2 - x2 * kf1)
            KO[b, 4, i] = km1 + (x2 * kf0 - x0 * kf2)
            KO[b, 5, i] = km2 + (x0 * kf1 - x1 * kf0)

    # ---- joint geometry: centres, relative twists
    for j in range(nj):
        p = joint_i[j, 0]
        ch = joint_i[j, 1]
        cl0, cl1, cl2 = centre_local[j, 0], centre_local[j, 1], centre_local[j, 2]
        rp0, rp1, rp2 = _vget(r, p, nb, 0), _vget(r, p, nb, 1), _vget(r, p, nb, 2)
        c0 = rp0 + _Rget(Rm, p, nb, 0, 0) * cl0 + _Rget(Rm, p, nb, 0, 1) * cl1
        c0 += _Rget(Rm, p, nb, 0, 2) * cl2
        c1 = rp1 + _Rget(Rm, p, nb, 1, 0) * cl0 + _Rget(Rm, p, nb, 1, 1) * cl1
        c1 += _Rget(Rm, p, nb, 1, 2) * cl2
        c2 = rp2 + _Rget(Rm, p, nb, 2, 0) * cl0 + _Rget(Rm, p, nb, 2, 1) * cl1
        c2 += _Rget(Rm, p, nb, 2, 2) * cl2
        centre[j, 0], centre[j, 1], centre[j, 2] = c0, c1, c2
        wc0, wc1, wc2 = w[ch, 0], w[ch, 1], w[ch, 2]
        wp0, wp1, wp2 = _vget(w, p, nb, 0), _vget(w, p, nb, 1), _vget(w, p, nb, 2)
        w_rel[j, 0], w_rel[j, 1], w_rel[j, 2] = wc0 - wp0, wc1 - wp1, wc2 - wp2
        e0, e1, e2 = c0 - r[ch, 0], c1 - r[ch, 1], c2 - r[ch, 2]
        f0, f1, f2 = c0 - rp0, c1 - rp1, c2 - rp2
        vc0 = v[ch, 0] + (wc1 * e2 - wc2 * e1)
        vc1 = v[ch, 1] + (wc2 * e0 - wc0 * e2)
        vc2 = v[ch, 2] + (wc0 * e1 - wc1 * e0)
        vp0 = _vget(v, p, nb, 0) + (wp1 * f2 - wp2 * f1)
        vp1 = _vget(v, p, nb, 1) + (wp2 * f0 - wp0 * f2)
        vp2 = _vget(v, p, nb, 2) + (wp0 * f1 - wp1 * f0)
        v_rel[j, 0], v_rel[j, 1], v_rel[j, 2] = vc0 - vp0, vc1 - vp1, vc2 - vp2

    # ---- friction directions, rates, unit wrenches at O; the laws' slope and offset
    for f in range(nf):
        j = fric_i[f, 0]
        ow = fric_i[f, 1]
        if fric_i[f, 3] != 0:  # isotropic: along the relative angular velocity
            x0, x1, x2 = w_rel[j, 0], w_rel[j, 1], w_rel[j, 2]
            mag = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
            if mag < eps:
                s_dir[f, 0], s_dir[f, 1], s_dir[f, 2] = 0.0, 0.0, 0.0
            else:
                s_dir[f, 0], s_dir[f, 1], s_dir[f, 2] = x0 / mag, x1 / mag, x2 / mag
            rates[f] = mag
        else:
            l0, l1, l2 = fric_local[f, 0], fric_local[f, 1], fric_local[f, 2]
            for i in range(3):
                s_dir[f, i] = (
                    _Rget(Rm, ow, nb, i, 0) * l0
                    + _Rget(Rm, ow, nb, i, 1) * l1
                    + _Rget(Rm, ow, nb, i, 2) * l2
                )
            if fric_i[f, 2] != 0:
                rates[f] = w_rel[j, 0] * s_dir[f, 0] + w_rel[j, 1] * s_dir[f, 1]
                rates[f] += w_rel[j, 2] * s_dir[f, 2]
            else:
                rates[f] = v_rel[j, 0] * s_dir[f, 0] + v_rel[j, 1] * s_dir[f, 1]
                rates[f] += v_rel[j, 2] * s_dir[f, 2]
        _law_pair(law, f, rates[f], slope, offset)
        d0, d1, d2 = s_dir[f, 0], s_dir[f, 1], s_dir[f, 2]
        if fric_i[f, 2] != 0:
            fO[f, 0], fO[f, 1], fO[f, 2] = 0.0, 0.0, 0.0
            fO[f, 3], fO[f, 4], fO[f, 5] = d0, d1, d2
        else:
            c0, c1, c2 = centre[j, 0], centre[j, 1], centre[j, 2]
            fO[f, 0], fO[f, 1], fO[f, 2] = d0, d1, d2
            fO[f, 3] = c1 * d2 - c2 * d1
            fO[f, 4] = c2 * d0 - c0 * d2
            fO[f, 5] = c0 * d1 - c1 * d0

    # ---- cut columns at O; sub-tree sums of the constant and the qdd parts (tree joints)
    for m_ in range(nl):
        j = cut_i[m_, 0]
        d0, d1, d2 = cut_local[m_, 0], cut_local[m_, 1], cut_local[m_, 2]
        if cut_i[m_, 1] != 0:
            c0, c1, c2 = centre[j, 0], centre[j, 1], centre[j, 2]
            C_O[0, m_], C_O[1, m_], C_O[2, m_] = d0, d1, d2
            C_O[3, m_] = c1 * d2 - c2 * d1
            C_O[4, m_] = c2 * d0 - c0 * d2
            C_O[5, m_] = c0 * d1 - c1 * d0
        else:
            C_O[0, m_], C_O[1, m_], C_O[2, m_] = 0.0, 0.0, 0.0
            C_O[3, m_], C_O[4, m_], C_O[5, m_] = d0, d1, d2
    for j in range(nj):
        for i in range(6):
            Wc[j, i] = 0.0
            for k in range(nq):
                WX[j, i, k] = 0.0
        if joint_i[j, 2] != 0:
            for b in range(nb):
                sb = sub[j, b]
                if sb != 0.0:
                    for i in range(6):
                        Wc[j, i] += sb * R0[b, i]
                        for k in range(nq):
                            WX[j, i, k] += sb * KO[b, i, k]

    # ---- free directions as twists at O; the system E X = -E0 (X = multipliers, qdd)
    for k in range(nfree):
        j = free_i[k, 0]
        ow = free_i[k, 1]
        l0, l1, l2 = free_local[k, 0], free_local[k, 1], free_local[k, 2]
        u0 = _Rget(Rm, ow, nb, 0, 0) * l0 + _Rget(Rm, ow, nb, 0, 1) * l1
        u0 += _Rget(Rm, ow, nb, 0, 2) * l2
        u1 = _Rget(Rm, ow, nb, 1, 0) * l0 + _Rget(Rm, ow, nb, 1, 1) * l1
        u1 += _Rget(Rm, ow, nb, 1, 2) * l2
        u2 = _Rget(Rm, ow, nb, 2, 0) * l0 + _Rget(Rm, ow, nb, 2, 1) * l1
        u2 += _Rget(Rm, ow, nb, 2, 2) * l2
        if free_i[k, 2] != 0:
            c0, c1, c2 = centre[j, 0], centre[j, 1], centre[j, 2]
            twist[k, 0] = c1 * u2 - c2 * u1
            twist[k, 1] = c2 * u0 - c0 * u2
            twist[k, 2] = c0 * u1 - c1 * u0
            twist[k, 3], twist[k, 4], twist[k, 5] = u0, u1, u2
        else:
            twist[k, 0], twist[k, 1], twist[k, 2] = u0, u1, u2
            twist[k, 3], twist[k, 4], twist[k, 5] = 0.0, 0.0, 0.0
        acc = 0.0
        for i in range(6):
            acc += twist[k, i] * Wc[j, i]
        ai = free_i[k, 3]
        if ai >= 0:
            acc -= tau[ai]
        E0[k] = acc
        for m_ in range(nl):
            cm = coef[j, m_]
            if cm == 0.0:
                E[k, m_] = 0.0
            else:
                acc = 0.0
                for i in range(6):
                    acc += twist[k, i] * C_O[i, m_]
                E[k, m_] = cm * acc
        for q_ in range(nq):
            acc = 0.0
            for i in range(6):
                acc += twist[k, i] * WX[j, i, q_]
            E[k, nl + q_] = acc
        # friction scalars' part of the equations: A = cmat[j] (twist . fO)
        for f in range(nf):
            cf = cmat[j, f]
            if cf == 0.0:
                Am[k, f] = 0.0
            else:
                acc = 0.0
                for i in range(6):
                    acc += twist[k, i] * fO[f, i]
                Am[k, f] = cf * acc
    cond = invert(E, Einv, nu, piv)
    if not (cond <= cond_max):
        info[1] = STATUS_SINGULAR
        for i in range(nq):
            qdd_out[i] = math.nan
        return
    # X0 = -Einv E0, Xs = -Einv A
    for u_ in range(nu):
        acc = 0.0
        for k in range(nfree):
            acc += Einv[u_, k] * E0[k]
        X0[u_] = -acc
    # joint forces at s = 0 (forces do not depend on the reference point)
    for j in range(nj):
        F0[j, 0], F0[j, 1], F0[j, 2] = _add_unknowns(
            j, nl, nq, coef, C_O, WX, X0, Wc[j, 0], Wc[j, 1], Wc[j, 2]
        )
    use_friction = friction and nf > 0
    if not use_friction:
        for i in range(nq):
            qdd_out[i] = X0[nl + i]
        return
    # Am is sparse: each column's nonzero rows are listed once (in ``piv``, free after the
    # inversion) and only they are summed, in increasing k (the same sums as the dense loop)
    for f in range(nf):
        nz = 0
        for k in range(nfree):
            if Am[k, f] != 0.0:
                piv[nz] = k
                nz += 1
        for u_ in range(nu):
            acc = 0.0
            for p_ in range(nz):
                k = int(piv[p_])
                acc += Einv[u_, k] * Am[k, f]
            Xs[u_, f] = -acc
    # ---- friction fixed point from the warm start s; the joint forces are
    # F = F0 + gsel fO s + C Xs_lam s + WX Xs_q s, never as an explicit (nj, 3, nf) map
    _forces(dims, coef, C_O, WX, gsel, fO, F0, Xs, s, Xsol, F, load)
    for i in range(na):
        acc = X0[nl + i]
        for f in range(nf):
            acc += Xs[nl + i, f] * s[f]
        mon[i] = acc
    done = False
    it = 2
    # Newton's matrix is factorised at the first step and kept while the steps contract fast
    # (each step at least CHORD_RATE times smaller than the one before, at most CHORD_MAX such
    # steps in a row), refreshed otherwise:
    # the load directions, all it depends on within a pose, barely turn as friction builds up;
    # with ``keep`` the factorisation of the last call starts the next (a plant's next step)
    keep = fopts[6] != 0.0
    refresh = not (keep and kept[0] == 1.0)
    nJ = 0
    if newton:
        for j in range(nj):
            jmap[j] = -1.0
        for f in range(nf):
            j = fric_i[f, 0]
            if jmap[j] < 0.0:
                jmap[j] = nJ
                jlist[nJ] = j
                nJ += 1
            slot[f] = jmap[j]
    prev_change = math.inf
    chord = 0
    while it <= max_iter:
        for f in range(nf):
            s_new[f] = slope[f] * load[fric_i[f, 0]] + offset[f]
        if newton and not refresh:
            chord += 1
            for f in range(nf):
                rhs[f] = s_new[f] - s[f]
            _newton_step(V, jac, jpiv, uslope, slot, rhs, t, nJ, nf)
            for f in range(nf):
                s[f] += rhs[f]
        elif newton:
            refresh = False
            chord = 0
            for f in range(nf):
                rhs[f] = s_new[f] - s[f]
            for j in range(nj):
                nrm = load[j]
                if nrm < 1e-300:
                    nrm = 1e-300
                F[j, 0] /= nrm
                F[j, 1] /= nrm
                F[j, 2] /= nrm
            # Newton's matrix I - diag(slope) P V (V: row J the gradient h = (F_j / |F_j|) .
            # dF_j/ds of friction joint J; P: each scalar's joint) through the smaller
            # K = I - V diag(slope) P, one row per friction joint (Woodbury)
            for J in range(nJ):
                _load_gradient(dims, int(jlist[J]), coef, C_O, WX, gsel, fO, Xs, F, hq, h)
                for J2 in range(nJ):
                    jac[J, J2] = 1.0 if J == J2 else 0.0
                for f in range(nf):
                    V[J, f] = h[f]
                    jac[J, int(slot[f])] -= slope[f] * h[f]
            for f in range(nf):
                uslope[f] = slope[f]
            if lu_factor(jac, jpiv, nJ)[0] != 0.0:
                kept[0] = 1.0 if keep else 0.0
                _newton_step(V, jac, jpiv, uslope, slot, rhs, t, nJ, nf)
            else:  # singular: rhs stays a substitution step, and the next one refreshes
                kept[0] = 0.0
                refresh = True
            for f in range(nf):
                s[f] += rhs[f]
        else:
            for f in range(nf):
                s[f] = s_new[f]
        change = 0.0
        big = 0.0
        for i in range(na):
            acc = X0[nl + i]
            for f in range(nf):
                acc += Xs[nl + i, f] * s[f]
            dt = abs(acc - mon[i])
            if dt > change:
                change = dt
            if abs(acc) > big:
                big = abs(acc)
            mon[i] = acc
        if change <= atol + rtol * big:
            done = True
            info[0] = it
            break
        if change > CHORD_RATE * prev_change or chord >= CHORD_MAX:
            refresh = True
        prev_change = change
        _forces(dims, coef, C_O, WX, gsel, fO, F0, Xs, s, Xsol, F, load)
        it += 1
    if not done:
        info[0] = max_iter
        info[1] = STATUS_NOT_CONVERGED
    finite = True
    for i in range(nq):
        qdd_out[i] = mon[i]
        finite = finite and math.isfinite(mon[i])
    if not (done and finite):
        # a NaN input (tau) stops at once (NaN changes nothing in the max above; the caller
        # flags the NaN qdd) and may have factorised a NaN matrix: the next call refreshes
        kept[0] = 0.0


@njit(cache=True)
def _newton_step(V, K, piv, uslope, slot, r, t, nJ, nf):
    """r <- (I - diag(uslope) P V)^-1 r = r + diag(uslope) P K^-1 V r, with K = I - V
    diag(uslope) P factored by :func:`~pkmdyn._linalg.lu_factor` (P: scalar f's friction
    joint ``slot[f]``); ``t`` (nJ,) scratch."""
    for J in range(nJ):
        acc = 0.0
        for f in range(nf):
            acc += V[J, f] * r[f]
        t[J] = acc
    lu_solve(K, piv, t, nJ)
    for f in range(nf):
        r[f] += uslope[f] * t[int(slot[f])]


@njit(cache=True, inline="always")
def _add_unknowns(j, nl, nq, coef, C_O, WX, X, x0, x1, x2):
    """(x0, x1, x2) + joint j's force from the unknowns X (the multipliers, then qdd): three
    independent sums in one pass over each (one loop per component is latency-bound)."""
    for m_ in range(nl):
        cm = coef[j, m_]
        if cm != 0.0:
            xm = cm * X[m_]
            x0 += C_O[0, m_] * xm
            x1 += C_O[1, m_] * xm
            x2 += C_O[2, m_] * xm
    for q_ in range(nq):
        xq = X[nl + q_]
        x0 += WX[j, 0, q_] * xq
        x1 += WX[j, 1, q_] * xq
        x2 += WX[j, 2, q_] * xq
    return x0, x1, x2


@njit(cache=True)
def _forces(dims, coef, C_O, WX, gsel, fO, F0, Xs, s, Xsol, F, load):
    """Joint forces F (nj, 3) [N] and their magnitudes ``load`` at friction scalars s, with
    Xsol = Xs s (the multipliers' and accelerations' friction part)."""
    nj, nl, nf, na = dims[1], dims[2], dims[3], dims[5]
    nq = na
    for u_ in range(nl + nq):
        acc = 0.0
        for f in range(nf):
            acc += Xs[u_, f] * s[f]
        Xsol[u_] = acc
    for j in range(nj):
        x0, x1, x2 = F0[j, 0], F0[j, 1], F0[j, 2]
        for f in range(nf):
            gs = gsel[j, f]
            if gs != 0.0:
                gs *= s[f]
                x0 += gs * fO[f, 0]
                x1 += gs * fO[f, 1]
                x2 += gs * fO[f, 2]
        x0, x1, x2 = _add_unknowns(j, nl, nq, coef, C_O, WX, Xsol, x0, x1, x2)
        F[j, 0], F[j, 1], F[j, 2] = x0, x1, x2
        load[j] = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)


@njit(cache=True)
def _load_gradient(dims, j, coef, C_O, WX, gsel, fO, Xs, Fhat, hq, h):
    """h (nf,) = Fhat_j . dF_j/ds, the gradient of joint j's load in the friction scalars
    (Fhat: the unit joint forces), through Xs rather than an explicit map."""
    nl, nf, na = dims[2], dims[3], dims[5]
    n0, n1, n2 = Fhat[j, 0], Fhat[j, 1], Fhat[j, 2]
    for q_ in range(na):
        hq[q_] = n0 * WX[j, 0, q_] + n1 * WX[j, 1, q_] + n2 * WX[j, 2, q_]
    for f in range(nf):
        acc = 0.0
        gs = gsel[j, f]
        if gs != 0.0:
            acc = gs * (n0 * fO[f, 0] + n1 * fO[f, 1] + n2 * fO[f, 2])
        for q_ in range(na):
            acc += hq[q_] * Xs[nl + q_, f]
        h[f] = acc
    for m_ in range(nl):
        cm = coef[j, m_]
        if cm != 0.0:
            hm = cm * (n0 * C_O[0, m_] + n1 * C_O[1, m_] + n2 * C_O[2, m_])
            for f in range(nf):
                h[f] += hm * Xs[m_, f]


@njit(cache=True)
def jcom_column(body, Rm, v, w, Jcom, i):
    """Column i of every body's COM Jacobian Jcom (nb, 6, nq) from the body motion at the unit
    generalised velocity e_i: (v + w x R c, w) [m/s, rad/s per unit of qd_i]."""
    nb = body.shape[0]
    for b in range(nb):
        c0, c1, c2 = body[b, 1], body[b, 2], body[b, 3]
        rho0 = Rm[b, 0, 0] * c0 + Rm[b, 0, 1] * c1 + Rm[b, 0, 2] * c2
        rho1 = Rm[b, 1, 0] * c0 + Rm[b, 1, 1] * c1 + Rm[b, 1, 2] * c2
        rho2 = Rm[b, 2, 0] * c0 + Rm[b, 2, 1] * c1 + Rm[b, 2, 2] * c2
        w0, w1, w2 = w[b, 0], w[b, 1], w[b, 2]
        Jcom[b, 0, i] = v[b, 0] + (w1 * rho2 - w2 * rho1)
        Jcom[b, 1, i] = v[b, 1] + (w2 * rho0 - w0 * rho2)
        Jcom[b, 2, i] = v[b, 2] + (w0 * rho1 - w1 * rho0)
        Jcom[b, 3, i], Jcom[b, 4, i], Jcom[b, 5, i] = w0, w1, w2


@njit(cache=True, parallel=True)
def forward_batch(
    dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
    law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts,
    Rm, r, v, a, w, wd, Jcom, tau, wext, has_ext, friction, s, qdd_out, info, ws, nchunk,
):  # fmt: skip
    """:func:`forward_sample` over N samples of given body motion (N, nb, ...) and COM
    Jacobians (N, nb, 6, nq) in parallel blocks; tau (N, na) or (1, na), wext (N, 6) or
    (1, 6), s (N, nf) (warm starts in, solutions out), qdd_out (N, nq), info (N, 2)."""
    N = Rm.shape[0]
    nchunk = max(1, min(N, nchunk))
    tau_all = tau.shape[0] == N
    ext_all = wext.shape[0] == N
    for ci in prange(nchunk):
        wk = np.zeros(ws)
        lo = ci * N // nchunk
        hi = (ci + 1) * N // nchunk
        for i in range(lo, hi):
            it = i if tau_all else 0
            ie = i if ext_all else 0
            forward_sample(
                dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
                fric_local, law, cut_i, cut_local, body, gravity, opts, cmat, gsel, fopts,
                Rm[i], r[i], v[i], a[i], w[i], wd[i], Jcom[i], tau[it], wext[ie], has_ext,
                friction, s[i], wk, qdd_out[i], info[i],
            )  # fmt: skip
