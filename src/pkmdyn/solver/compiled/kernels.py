"""Numba kernels of the friction-converged reaction solve, one sample at a time.

The same equations as :mod:`pkmdyn.solver.tree` (spanning-tree elimination), the body wrenches
of :func:`pkmdyn.solver.body_wrenches`, the joint geometry of :mod:`pkmdyn.solver.geometry` and
the friction iteration of :mod:`pkmdyn.solver.reactions` (substitution with the same stopping
rule, or Newton's method on the friction scalars), written as scalar loops over one sample so
that nothing is allocated per sample. All quantities SI, base frame; wrenches (F; M).

Array arguments are those of :meth:`pkmdyn.solver.compiled.lower.Lowered.args` followed by one
sample's body motion (R (nb, 3, 3), r, v, a, w, wd (nb, 3)), the external wrench (6,) on the
load body at its origin, a float workspace and the outputs. ``info`` receives (solves,
status, engineering solves) with status 0 ok, 1 singular system, 2 friction not converged.
"""

from __future__ import annotations

import math

import numpy as np

from ..._jit import njit, prange, view
from ..._linalg import invert, lu_factor, lu_solve

__all__ = ["batch_motion", "solve_sample"]

STATUS_OK = 0
STATUS_SINGULAR = 1
STATUS_NOT_CONVERGED = 2


@njit(cache=True, inline="always")
def _Rget(Rm, b, nb, i, k):
    if b >= nb:
        return 1.0 if i == k else 0.0
    return Rm[b, i, k]


@njit(cache=True, inline="always")
def _vget(x, b, nb, i):
    if b >= nb:
        return 0.0
    return x[b, i]


@njit(cache=True)
def _add_cut(nj, joint_i, coef, C_O, lam, W, out):
    """out (nj, 6) = W + the cut multipliers' wrenches at O, sum over m of coef[j, m] C_O[:, m]
    lam[m] over the joint's nonzero m (``joint_i[j, 3:]``, see :class:`.lower.Lowered`). The six
    components are independent sums: one pass over each joint's nonzero coefficients keeps the
    loop's trip count to one per joint and the additions out of one long dependency chain (a
    loop per component, latency- and branch-bound, was 0.9 us of a 3.4 us frictionless lomp
    pose; this is 0.5 us faster)."""
    for j in range(nj):
        x0, x1, x2, x3, x4, x5 = W[j, 0], W[j, 1], W[j, 2], W[j, 3], W[j, 4], W[j, 5]
        for p in range(4, 4 + joint_i[j, 3]):
            m = joint_i[j, p]
            lm = coef[j, m] * lam[m]
            x0 += C_O[0, m] * lm
            x1 += C_O[1, m] * lm
            x2 += C_O[2, m] * lm
            x3 += C_O[3, m] * lm
            x4 += C_O[4, m] * lm
            x5 += C_O[5, m] * lm
        out[j, 0], out[j, 1], out[j, 2], out[j, 3], out[j, 4], out[j, 5] = x0, x1, x2, x3, x4, x5


@njit(cache=True)
def _friction_direct(dims, joint_i, kappa, fric_i, centre, s_dir, s, fj, g):
    """The friction scalars' own wrenches at O, fj (nj, 6), and their direct part of the joint
    wrenches, g (nj, 6): a cut joint carries its own friction, a tree joint minus the cut
    friction below it."""
    nj, nf = dims[1], dims[3]
    for j in range(nj):
        for i in range(6):
            fj[j, i] = 0.0
    for f in range(nf):
        sf = s[f]
        if sf == 0.0:
            continue
        j = fric_i[f, 0]
        d0, d1, d2 = s_dir[f, 0], s_dir[f, 1], s_dir[f, 2]
        if fric_i[f, 2] != 0:
            fj[j, 3] += sf * d0
            fj[j, 4] += sf * d1
            fj[j, 5] += sf * d2
        else:
            c0, c1, c2 = centre[j, 0], centre[j, 1], centre[j, 2]
            fj[j, 0] += sf * d0
            fj[j, 1] += sf * d1
            fj[j, 2] += sf * d2
            fj[j, 3] += sf * (c1 * d2 - c2 * d1)
            fj[j, 4] += sf * (c2 * d0 - c0 * d2)
            fj[j, 5] += sf * (c0 * d1 - c1 * d0)
    for j in range(nj):
        if joint_i[j, 2] == 0:
            for i in range(6):
                g[j, i] = fj[j, i]
        else:
            for i in range(6):
                g[j, i] = 0.0
            for c in range(nj):
                kc = kappa[j, c]
                if kc != 0.0 and joint_i[c, 2] == 0:
                    for i in range(6):
                        g[j, i] -= kc * fj[c, i]


@njit(cache=True)
def _friction_part(
    dims, joint_i, coef, kappa, free_i, fric_i, cut_i,
    centre, s_dir, twist, C_O, E, Ainv, s,
    fj, g, e, lam_s, tau_s, X,
):  # fmt: skip
    """Linear part of the wrenches at O, X (nj, 6), and tau_s (na,) for friction scalars s."""
    nj, nl, nfree = dims[1], dims[2], dims[4]
    _friction_direct(dims, joint_i, kappa, fric_i, centre, s_dir, s, fj, g)
    for k in range(nfree):
        j = free_i[k, 0]
        acc = 0.0
        for i in range(6):
            acc += twist[k, i] * (g[j, i] - fj[j, i])
        e[k] = acc
    # lam_s = -A^-1 e_free; tau_s = B lam_s + e_act
    for m in range(nl):
        acc = 0.0
        r = 0
        for k in range(nfree):
            if free_i[k, 3] < 0:
                acc += Ainv[m, r] * e[k]
                r += 1
        lam_s[m] = -acc
    for k in range(nfree):
        a = free_i[k, 3]
        if a >= 0:
            acc = e[k]
            for m in range(nl):
                acc += E[k, m] * lam_s[m]
            tau_s[a] = acc
    _add_cut(nj, joint_i, coef, C_O, lam_s, g, X)


@njit(cache=True)
def _friction_map(
    dims, joint_i, coef, kappa, free_i, fric_i, centre, s_dir, twist, C_O, E, Ainv,
    T, G, e, lam,
):  # fmt: skip
    """The explicit affine map of the friction scalars: actuator forces tau_s = T s (T (na, nf))
    and joint forces X = G s (G (nj, 3, nf)) [N per unit scalar], one column per scalar from its
    unit wrench (only its joint and, for a cut joint, the tree joints above it are touched).

    Sparse: the nonzero cut coefficients of each joint come from ``joint_i[j, 3:]``,
    and each scalar's multipliers are accumulated from its few nonzero free-direction terms
    only; the same operations in the same order as the dense loops, so the same floats."""
    nj, nl, nf, nfree = dims[1], dims[2], dims[3], dims[4]
    for f in range(nf):
        jf = fric_i[f, 0]
        d0, d1, d2 = s_dir[f, 0], s_dir[f, 1], s_dir[f, 2]
        if fric_i[f, 2] != 0:
            u0, u1, u2, u3, u4, u5 = 0.0, 0.0, 0.0, d0, d1, d2
        else:
            c0, c1, c2 = centre[jf, 0], centre[jf, 1], centre[jf, 2]
            u0, u1, u2 = d0, d1, d2
            u3, u4, u5 = c1 * d2 - c2 * d1, c2 * d0 - c0 * d2, c0 * d1 - c1 * d0
        jf_cut = joint_i[jf, 2] == 0
        for m in range(nl):
            lam[m] = 0.0
        # e = twist . (g - fj): g - fj is -u on a tree joint's own row, -kappa u on the tree
        # joints above a cut joint; lam = -A^-1 e_free, accumulated column by column of A^-1
        r = 0
        for k in range(nfree):
            j = free_i[k, 0]
            ck = 0.0
            if j == jf:
                if not jf_cut:
                    ck = -1.0
            elif jf_cut and joint_i[j, 2] != 0:
                ck = -kappa[j, jf]
            if ck == 0.0:
                ek = 0.0
            else:
                ek = ck * (
                    twist[k, 0] * u0 + twist[k, 1] * u1 + twist[k, 2] * u2
                    + twist[k, 3] * u3 + twist[k, 4] * u4 + twist[k, 5] * u5
                )  # fmt: skip
            e[k] = ek
            if free_i[k, 3] < 0:
                if ek != 0.0:
                    for m in range(nl):
                        lam[m] -= Ainv[m, r] * ek
                r += 1
        for k in range(nfree):
            a = free_i[k, 3]
            if a >= 0:
                acc = e[k]
                for m in range(nl):
                    acc += E[k, m] * lam[m]
                T[a, f] = acc
        for j in range(nj):
            if j == jf and jf_cut:
                x0, x1, x2 = u0, u1, u2
            elif jf_cut and joint_i[j, 2] != 0 and kappa[j, jf] != 0.0:
                kc = kappa[j, jf]
                x0, x1, x2 = -kc * u0, -kc * u1, -kc * u2
            else:
                x0, x1, x2 = 0.0, 0.0, 0.0
            for q in range(4, 4 + joint_i[j, 3]):
                m = joint_i[j, q]
                lm = coef[j, m] * lam[m]
                x0 += C_O[0, m] * lm
                x1 += C_O[1, m] * lm
                x2 += C_O[2, m] * lm
            G[j, 0, f] = x0
            G[j, 1, f] = x1
            G[j, 2, f] = x2


@njit(cache=True)
def _friction_lam(
    dims, joint_i, kappa, free_i, fric_i, centre, s_dir, twist, AinvT, LamT, Tdir, dl,
):  # fmt: skip
    """The friction scalars' map through the multipliers, for the substitution iteration:
    LamT (nf, nl) = (d lam / d s)^T, Tdir (na, nf) the direct part of d tau / d s (tau_s = Tdir
    s + B Lam s), and the direct joint-force terms as rows (j, f, c) of ``dl``: joint j gets
    c s_f d_f [N]. ``AinvT`` is the transposed inverse of the free rows' matrix. Returns the
    number of rows of ``dl``.

    The unit wrench of a scalar touches only its joint and, for a cut joint, the tree joints
    above it: its nonzero free-direction terms are listed in ``fric_i[f, 4:]`` (see
    :class:`.lower.Lowered`), so a column costs a few multiples of nl; the joint forces of a
    step are then W0 + C Lam s + the direct terms (nl nf + 3 nj nnz), where the explicit
    (nj, 3, nf) map that Newton needs (:func:`_friction_map`) costs 3 nj nnz per column to
    build. Transposed, each scalar's multipliers are one contiguous row, updated from
    contiguous rows of AinvT (vectorised; strided columns were a third of this function's
    time on stewart). The unit wrench and free-direction terms are written out as in
    :func:`_friction_map` on purpose: as a function called per (scalar, direction) they made
    this map 4x slower."""
    nj, nl, nf, nfree, na = dims[1], dims[2], dims[3], dims[4], dims[5]
    nd = 0
    for f in range(nf):
        jf = fric_i[f, 0]
        d0, d1, d2 = s_dir[f, 0], s_dir[f, 1], s_dir[f, 2]
        if fric_i[f, 2] != 0:
            u0, u1, u2, u3, u4, u5 = 0.0, 0.0, 0.0, d0, d1, d2
        else:
            c0, c1, c2 = centre[jf, 0], centre[jf, 1], centre[jf, 2]
            u0, u1, u2 = d0, d1, d2
            u3, u4, u5 = c1 * d2 - c2 * d1, c2 * d0 - c0 * d2, c0 * d1 - c1 * d0
        jf_cut = joint_i[jf, 2] == 0
        for m in range(nl):
            LamT[f, m] = 0.0
        for a in range(na):
            Tdir[a, f] = 0.0
        # e = twist . (g - fj): g - fj is -u on a tree joint's own row, -kappa u on the tree
        # joints above a cut joint; lam = -A^-1 e_free, accumulated row by row of AinvT
        for p in range(5, 5 + fric_i[f, 4]):
            k = fric_i[f, p]
            j = free_i[k, 0]
            ck = -1.0 if j == jf else -kappa[j, jf]
            ek = ck * (
                twist[k, 0] * u0 + twist[k, 1] * u1 + twist[k, 2] * u2
                + twist[k, 3] * u3 + twist[k, 4] * u4 + twist[k, 5] * u5
            )  # fmt: skip
            a = free_i[k, 3]
            if a >= 0:
                Tdir[a, f] = ek
            elif ek != 0.0:
                r = fric_i[f, p + nfree]
                for m in range(nl):
                    LamT[f, m] -= AinvT[r, m] * ek
        if jf_cut and fric_i[f, 2] == 0:  # a force on a cut joint: it and the tree above it
            dl[nd, 0], dl[nd, 1], dl[nd, 2] = jf, f, 1.0
            nd += 1
            for j in range(nj):
                if joint_i[j, 2] != 0 and kappa[j, jf] != 0.0:
                    dl[nd, 0], dl[nd, 1], dl[nd, 2] = j, f, -kappa[j, jf]
                    nd += 1
    return nd


@njit(cache=True)
def _law(law, f, load_unit, rate):
    """Friction law of scalar f at normal load ``load_unit`` [N] and rate (docs/model.md §5)."""
    kind = law[f, 0]
    if kind < 0.0:
        return 0.0
    r, mu_c, mu_v, mu_s, v_s, v_r, eps = (
        law[f, 1], law[f, 2], law[f, 3], law[f, 4], law[f, 5], law[f, 6], law[f, 7]
    )  # fmt: skip
    if v_r > 0.0:
        sg = math.tanh(rate / v_r)
    else:
        if abs(rate) < eps:
            rate = 0.0
        sg = 1.0 if rate > 0.0 else (-1.0 if rate < 0.0 else 0.0)
    mu = mu_c
    if kind == 1.0:
        x = rate / v_s
        mu = mu_c + (mu_s - mu_c) * math.exp(-(x * x))
    return -r * (mu * load_unit * sg + mu_v * r * rate)


@njit(cache=True, inline="always")
def _law_pair(law, f, rate, slope, offset):
    """slope[f], offset[f] of the law of scalar f in the normal load at ``rate``, one evaluation
    of the rate terms: the same values as ``_law(.., 1, rate) - _law(.., 0, rate)`` and
    ``_law(.., 0, rate)``."""
    kind = law[f, 0]
    if kind < 0.0:
        offset[f] = 0.0
        slope[f] = 0.0
        return
    r, mu_c, mu_v, mu_s, v_s, v_r, eps = (
        law[f, 1], law[f, 2], law[f, 3], law[f, 4], law[f, 5], law[f, 6], law[f, 7]
    )  # fmt: skip
    if v_r > 0.0:
        sg = math.tanh(rate / v_r)
    else:
        if abs(rate) < eps:
            rate = 0.0
        sg = 1.0 if rate > 0.0 else (-1.0 if rate < 0.0 else 0.0)
    mu = mu_c
    if kind == 1.0:
        x = rate / v_s
        mu = mu_c + (mu_s - mu_c) * math.exp(-(x * x))
    off = -r * (mu * 0.0 * sg + mu_v * r * rate)
    offset[f] = off
    slope[f] = -r * (mu * 1.0 * sg + mu_v * r * rate) - off


@njit(cache=True)
def solve_sample(
    dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
    law, cut_i, cut_local, body, gravity, opts,
    Rm, r, v, a, w, wd, wext, has_ext, friction, wk, tau_out, W_out, want_W, info,
):  # fmt: skip
    """Actuator forces tau_out (na,) [N] and, if want_W, every joint's whole wrench W_out
    (nj, 6) [N, N·m] at its centre for one sample; info = (solves, status, engineering)."""
    nb, nj, nl, nf, nfree, na, load_body = (
        dims[0], dims[1], dims[2], dims[3], dims[4], dims[5], dims[6]
    )  # fmt: skip
    atol, rtol, max_iter, eps, eng_tol = opts[0], opts[1], int(opts[2]), opts[3], opts[4]
    newton = opts[5] != 0.0
    cond_max = opts[6]
    # ---- carve the workspace (see lower.workspace_size)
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
    W0 = view(wk, o, (nj, 6))
    o += nj * 6
    E = view(wk, o, (nfree, nl))
    o += nfree * nl
    A = view(wk, o, (nl, nl))
    o += nl * nl
    Ainv = view(wk, o, (nl, nl))
    o += nl * nl
    E0 = wk[o : o + nfree]
    o += nfree
    lam0 = wk[o : o + nl]
    o += nl
    lam_s = wk[o : o + nl]
    o += nl
    tau0 = wk[o : o + na]
    o += na
    tau_s = wk[o : o + na]
    o += na
    mon = wk[o : o + na]
    o += na
    s = wk[o : o + nf]
    o += nf
    s_new = wk[o : o + nf]
    o += nf
    fj = view(wk, o, (nj, 6))
    o += nj * 6
    g = view(wk, o, (nj, 6))
    o += nj * 6
    e = wk[o : o + nfree]
    o += nfree
    F = view(wk, o, (nj, 3))
    o += nj * 3
    load = wk[o : o + nj]
    o += nj
    G = view(wk, o, (nj, 3, nf))
    o += nj * 3 * nf
    jac = view(wk, o, (nf, nf))
    o += nf * nf
    rhs = wk[o : o + nf]
    o += nf
    jpiv = wk[o : o + nf]
    o += nf
    X = view(wk, o, (nj, 6))
    o += nj * 6
    T = view(wk, o, (na, nf))
    o += na * nf
    LamT = view(wk, o, (nf, nl))
    o += nl * nf
    dterm = view(wk, o, (nf * (nj + 1), 3))
    o += nf * (nj + 1) * 3
    info[0] = 1
    info[1] = STATUS_OK
    info[2] = 1

    # ---- body wrenches: inertial - applied, referred to O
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
        # w x rho, w x (w x rho), wd x rho
        p0 = w1 * rho2 - w2 * rho1
        p1 = w2 * rho0 - w0 * rho2
        p2 = w0 * rho1 - w1 * rho0
        acc0 = a[b, 0] + (d1 * rho2 - d2 * rho1) + (w1 * p2 - w2 * p1)
        acc1 = a[b, 1] + (d2 * rho0 - d0 * rho2) + (w2 * p0 - w0 * p2)
        acc2 = a[b, 2] + (d0 * rho1 - d1 * rho0) + (w0 * p1 - w1 * p0)
        # base-frame inertia I = R I_loc R^T applied to w and wd
        # t = R^T w, u = I_loc t, Iw = R u (same for wd)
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

    # ---- friction directions and rates, the laws' slope and offset in the load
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

    # ---- cut columns at O, constant sub-tree wrenches of the tree joints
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
        if joint_i[j, 2] != 0:
            x0, x1, x2, x3, x4, x5 = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
            for b in range(nb):  # sub is 0/1: no branch on it (a data-dependent one is dearer)
                sb = sub[j, b]
                x0 += sb * R0[b, 0]
                x1 += sb * R0[b, 1]
                x2 += sb * R0[b, 2]
                x3 += sb * R0[b, 3]
                x4 += sb * R0[b, 4]
                x5 += sb * R0[b, 5]
            Wc[j, 0], Wc[j, 1], Wc[j, 2], Wc[j, 3], Wc[j, 4], Wc[j, 5] = x0, x1, x2, x3, x4, x5

    # ---- free directions as twists at O, the reduced system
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
        E0[k] = acc
        for m_ in range(nl):
            E[k, m_] = 0.0
        t0, t1, t2 = twist[k, 0], twist[k, 1], twist[k, 2]
        t3, t4, t5 = twist[k, 3], twist[k, 4], twist[k, 5]
        for p_ in range(4, 4 + joint_i[j, 3]):
            m_ = joint_i[j, p_]
            E[k, m_] = coef[j, m_] * (
                t0 * C_O[0, m_] + t1 * C_O[1, m_] + t2 * C_O[2, m_]
                + t3 * C_O[3, m_] + t4 * C_O[4, m_] + t5 * C_O[5, m_]
            )  # fmt: skip
    # A: the free (non-actuated) rows; its explicit inverse, applied below to one sparse
    # column per friction scalar (see pkmdyn._linalg for why not LU and an estimate)
    rr = 0
    for k in range(nfree):
        if free_i[k, 3] < 0:
            for m_ in range(nl):
                A[rr, m_] = E[k, m_]
            rr += 1
    singular = not (invert(A, Ainv, nl, lam_s) <= cond_max)  # lam_s: pivot scratch
    if singular:
        info[1] = STATUS_SINGULAR
        for i in range(na):
            tau_out[i] = math.nan
        return
    # ---- frictionless solution: lam0 = -A^-1 E0_free, tau0 = B lam0 + E0_act
    for m_ in range(nl):
        acc = 0.0
        rr = 0
        for k in range(nfree):
            if free_i[k, 3] < 0:
                acc += Ainv[m_, rr] * E0[k]
                rr += 1
        lam0[m_] = -acc
    for k in range(nfree):
        ai = free_i[k, 3]
        if ai >= 0:
            acc = E0[k]
            for m_ in range(nl):
                acc += E[k, m_] * lam0[m_]
            tau0[ai] = acc
    _add_cut(nj, joint_i, coef, C_O, lam0, Wc, W0)
    # W0 to the joint centres
    for j in range(nj):
        c0, c1, c2 = centre[j, 0], centre[j, 1], centre[j, 2]
        F0_, F1_, F2_ = W0[j, 0], W0[j, 1], W0[j, 2]
        W0[j, 3] -= c1 * F2_ - c2 * F1_
        W0[j, 4] -= c2 * F0_ - c0 * F2_
        W0[j, 5] -= c0 * F1_ - c1 * F0_

    use_friction = friction and nf > 0
    for f in range(nf):
        s[f] = 0.0
    if use_friction:
        for i in range(na):
            mon[i] = tau0[i]
        for j in range(nj):
            F[j, 0], F[j, 1], F[j, 2] = W0[j, 0], W0[j, 1], W0[j, 2]
            load[j] = math.sqrt(F[j, 0] * F[j, 0] + F[j, 1] * F[j, 1] + F[j, 2] * F[j, 2])
        # Newton needs the explicit map (tau_s = T s, joint forces W0 + G s); substitution
        # goes through the multipliers (lam_s = Lam s, T holding the direct part)
        nd = 0
        if newton:
            _friction_map(
                dims, joint_i, coef, kappa, free_i, fric_i, centre, s_dir, twist, C_O, E, Ainv,
                T, G, e, lam_s,
            )  # fmt: skip
        else:
            for m_ in range(nl):  # A is free after the inversion: it holds Ainv^T
                for k in range(nl):
                    A[m_, k] = Ainv[k, m_]
            nd = _friction_lam(
                dims, joint_i, kappa, free_i, fric_i, centre, s_dir, twist, A, LamT, T, dterm
            )
        done = False
        done_eng = eng_tol <= 0.0
        it = 2
        while it <= max_iter:
            for f in range(nf):
                s_new[f] = slope[f] * load[fric_i[f, 0]] + offset[f]
            if newton:
                for f in range(nf):
                    rhs[f] = s_new[f] - s[f]
                for j in range(nj):
                    nrm = load[j]
                    if nrm < 1e-300:
                        nrm = 1e-300
                    F[j, 0] /= nrm
                    F[j, 1] /= nrm
                    F[j, 2] /= nrm
                for f in range(nf):
                    j = fric_i[f, 0]
                    sl = slope[f]
                    for f2 in range(nf):
                        dl = F[j, 0] * G[j, 0, f2] + F[j, 1] * G[j, 1, f2] + F[j, 2] * G[j, 2, f2]
                        jac[f, f2] = (1.0 if f == f2 else 0.0) - sl * dl
                if lu_factor(jac, jpiv, nf)[0] != 0.0:  # singular: rhs stays a substitution step
                    lu_solve(jac, jpiv, rhs, nf)
                for f in range(nf):
                    s[f] += rhs[f]
            else:
                for f in range(nf):
                    s[f] = s_new[f]
            if not newton:
                for m_ in range(nl):  # as independent sums over f, not one chain per m
                    lam_s[m_] = 0.0
                for f in range(nf):
                    sf = s[f]
                    for m_ in range(nl):
                        lam_s[m_] += LamT[f, m_] * sf
                for k in range(nfree):
                    ai = free_i[k, 3]
                    if ai >= 0:
                        acc = 0.0
                        for f in range(nf):
                            acc += T[ai, f] * s[f]
                        for m_ in range(nl):
                            acc += E[k, m_] * lam_s[m_]
                        tau_s[ai] = acc
            change = 0.0
            big = 0.0
            for i in range(na):
                if newton:
                    acc = 0.0
                    for f in range(nf):
                        acc += T[i, f] * s[f]
                else:
                    acc = tau_s[i]
                tn = tau0[i] + acc
                dt = abs(tn - mon[i])
                if dt > change:
                    change = dt
                if abs(tn) > big:
                    big = abs(tn)
                mon[i] = tn
            for j in range(nj):
                x0 = W0[j, 0]
                x1 = W0[j, 1]
                x2 = W0[j, 2]
                if newton:
                    for f in range(nf):
                        sf = s[f]
                        x0 += G[j, 0, f] * sf
                        x1 += G[j, 1, f] * sf
                        x2 += G[j, 2, f] * sf
                else:
                    for p_ in range(4, 4 + joint_i[j, 3]):
                        m_ = joint_i[j, p_]
                        lm = coef[j, m_] * lam_s[m_]
                        x0 += C_O[0, m_] * lm
                        x1 += C_O[1, m_] * lm
                        x2 += C_O[2, m_] * lm
                F[j, 0], F[j, 1], F[j, 2] = x0, x1, x2
            if not newton:
                for p_ in range(nd):
                    j = int(dterm[p_, 0])
                    f = int(dterm[p_, 1])
                    cs = dterm[p_, 2] * s[f]
                    F[j, 0] += cs * s_dir[f, 0]
                    F[j, 1] += cs * s_dir[f, 1]
                    F[j, 2] += cs * s_dir[f, 2]
            for j in range(nj):
                load[j] = math.sqrt(F[j, 0] * F[j, 0] + F[j, 1] * F[j, 1] + F[j, 2] * F[j, 2])
            if not done_eng and change < eng_tol:
                done_eng = True
                info[2] = it
            if change <= atol + rtol * big:
                done = True
                info[0] = it
                if not done_eng:
                    info[2] = it
                break
            it += 1
        if not done:
            info[0] = max_iter
            info[1] = STATUS_NOT_CONVERGED
    # ---- outputs
    if use_friction:
        if want_W and newton:
            _friction_part(
                dims, joint_i, coef, kappa, free_i, fric_i, cut_i, centre, s_dir, twist,
                C_O, E, Ainv, s, fj, g, e, lam_s, tau_s, X,
            )  # fmt: skip
        elif want_W:  # lam_s = Lam s of the last step
            _friction_direct(dims, joint_i, kappa, fric_i, centre, s_dir, s, fj, g)
            _add_cut(nj, joint_i, coef, C_O, lam_s, g, X)
        # the forces of the last iterate (the same whichever outputs are asked for)
        for i in range(na):
            tau_out[i] = mon[i]
    else:
        for i in range(na):
            tau_out[i] = tau0[i]
    if want_W:
        for j in range(nj):
            if use_friction:
                c0, c1, c2 = centre[j, 0], centre[j, 1], centre[j, 2]
                x0, x1, x2 = X[j, 0], X[j, 1], X[j, 2]
                W_out[j, 0] = W0[j, 0] + x0
                W_out[j, 1] = W0[j, 1] + x1
                W_out[j, 2] = W0[j, 2] + x2
                W_out[j, 3] = W0[j, 3] + (X[j, 3] - (c1 * x2 - c2 * x1))
                W_out[j, 4] = W0[j, 4] + (X[j, 4] - (c2 * x0 - c0 * x2))
                W_out[j, 5] = W0[j, 5] + (X[j, 5] - (c0 * x1 - c1 * x0))
            else:
                for i in range(6):
                    W_out[j, i] = W0[j, i]


@njit(cache=True, parallel=True)
def batch_motion(
    dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
    law, cut_i, cut_local, body, gravity, opts,
    Rm, r, v, a, w, wd, wext, has_ext, friction, tau_out, W_out, want_W, info, nchunk,
):  # fmt: skip
    """:func:`solve_sample` over N samples of given body motion (N, nb, ...) in parallel.

    ``wext`` (N, 6) or (1, 6) (one wrench for all); ``W_out`` (N, nj, 6), or (1, nj, 6) and
    unused when not ``want_W``; ``info`` (N, 3) int; ``nchunk`` blocks of samples share a
    workspace (a few per thread)."""
    N = Rm.shape[0]
    nchunk = max(1, min(N, nchunk))
    ws = dims[7]
    ext_all = wext.shape[0] == N
    for ci in prange(nchunk):
        wk = np.zeros(ws)
        lo = ci * N // nchunk
        hi = (ci + 1) * N // nchunk
        for i in range(lo, hi):
            solve_sample(
                dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i,
                fric_local, law, cut_i, cut_local, body, gravity, opts,
                Rm[i], r[i], v[i], a[i], w[i], wd[i], wext[i if ext_all else 0], has_ext,
                friction, wk, tau_out[i], W_out[i if want_W else 0], want_W, info[i],
            )  # fmt: skip


@njit(cache=True, inline="always")
def unpack(fb, ib):
    """Views of :meth:`Lowered.args` from the blobs of :func:`~.lower.pack` (same order)."""
    dims = ib[:8]
    nb, nj, nl, nf, nfree = ib[0], ib[1], ib[2], ib[3], ib[4]
    o = 16
    joint_i = view(ib, o, (nj, 4 + nl))
    o += nj * (4 + nl)
    free_i = view(ib, o, (nfree, 4))
    o += nfree * 4
    fric_i = view(ib, o, (nf, 5 + 2 * nfree))
    o += nf * (5 + 2 * nfree)
    cut_i = view(ib, o, (nl, 2))
    o = 0
    centre_local = view(fb, o, (nj, 3))
    o += nj * 3
    sub = view(fb, o, (nj, nb))
    o += nj * nb
    coef = view(fb, o, (nj, nl))
    o += nj * nl
    kappa = view(fb, o, (nj, nj))
    o += nj * nj
    free_local = view(fb, o, (nfree, 3))
    o += nfree * 3
    fric_local = view(fb, o, (nf, 3))
    o += nf * 3
    law = view(fb, o, (nf, 8))
    o += nf * 8
    cut_local = view(fb, o, (nl, 3))
    o += nl * 3
    body = view(fb, o, (nb, 13))
    o += nb * 13
    gravity = fb[o : o + 3]
    o += 3
    opts = fb[o : o + 8]
    return (
        dims, joint_i, centre_local, sub, coef, kappa, free_i, free_local, fric_i, fric_local,
        law, cut_i, cut_local, body, gravity, opts,
    )  # fmt: skip


@njit(cache=True, inline="always")
def unpack_fd(fb, ib):
    """(cmat (nj, nf), gsel (nj, nf), fopts (8,)) of the forward kernel from the blobs."""
    nb, nj, nl, nf, nfree = ib[0], ib[1], ib[2], ib[3], ib[4]
    o = nj * 3 + nj * nb + nj * nl + nj * nj + nfree * 3 + nf * 3 + nf * 8 + nl * 3 + nb * 13
    o += 11
    cmat = view(fb, o, (nj, nf))
    o += nj * nf
    gsel = view(fb, o, (nj, nf))
    o += nj * nf
    fopts = fb[o : o + 8]
    return cmat, gsel, fopts


@njit(cache=True, inline="always")
def unpack_kin(fb, ib):
    """(geo (r, c) float, idx (n,) int) of the mechanism kinematics kernel from the blobs."""
    o, r, c, oi, n = ib[9], ib[10], ib[11], ib[12], ib[13]
    return view(fb, o, (r, c)), ib[oi : oi + n]
