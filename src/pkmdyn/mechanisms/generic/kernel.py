"""Numba kernel of the generic loop-closure kinematics for one sample (the compiled twin of
:mod:`.closure`, which is its numpy oracle; tests/test_generic_kernel.py ties them to 1e-12).

:func:`motion` writes every body's frame motion (R, r, v, a, w, wd; base frame, SI) for one
(q, qd, qdd) into preallocated arrays: Newton on the loop closure warm-started from the state
``ks`` of the previous call (or the reference configuration), LU with partial pivoting, then
the exact rate and acceleration solves with the same factorisation. :func:`com_jacobian`
reuses that state. :func:`params` packs a :class:`~pkmdyn.model.kintree.KinematicTree` once
into a float and an int array whose layout is named by the offsets in :data:`IX` / ``HEAD``.

Status codes returned by :func:`motion`: 0 converged, 1 no convergence within ``max_iter``
steps, 2 singular loop-closure Jacobian, 3 another assembly mode than the reference's.
"""

from __future__ import annotations

import math

import numpy as np

from ..._jit import njit, view
from ..._linalg import lu_factor, lu_solve

__all__ = ["IX", "STATUS", "com_jacobian", "motion", "params", "screen", "state_size"]

#: names of the int header entries (sizes, then offsets of each array in idx / geo)
IX = (
    "nb", "nv", "nball", "nr", "nq", "na", "max_iter", "sign",
    "order", "parent", "ball", "v_first", "v_count", "v_rot", "v_chain", "anc",
    "cut_parent", "cut_child", "row_cut", "row_rot", "q_kind", "q_index", "q_comp", "euler",
    "act_v", "col_pos",
    "g_R0", "g_t0", "g_cp", "g_v_axis", "g_v_ref", "g_cut_cp", "g_cut_cc", "g_row_n", "g_row_m",
    "g_tol", "g_max_step",
)  # fmt: skip
H = {n: i for i, n in enumerate(IX)}
HEAD = len(IX)
STATUS = {
    1: "did not converge (a pose the machine cannot reach?)",
    2: "singular loop-closure Jacobian",
    3: "another assembly mode than the reference configuration's",
}

(NB, NV, NBALL, NR, NQ, NA, MAXIT, SIGN, O_ORDER, O_PARENT, O_BALL, O_VFIRST, O_VCOUNT, O_VROT,
 O_VCHAIN, O_ANC, O_CUTP, O_CUTC, O_ROWCUT, O_ROWROT, O_QKIND, O_QINDEX, O_QCOMP, O_EULER,
 O_ACTV, O_COLPOS, G_R0, G_T0, G_CP, G_VAXIS, G_VREF, G_CUTCP, G_CUTCC, G_ROWN, G_ROWM, G_TOL,
 G_MAXSTEP) = range(HEAD)  # fmt: skip


def params(mech, *, tol: float = 1e-13, max_iter: int = 50, max_step: float = 0.3):
    """The kinematic tree of a :class:`~pkmdyn.mechanisms.generic.Generic` as (geo (1, n)
    float, idx int), with the Newton options and the reference's branch sign."""
    kt = mech.kt
    if kt.nr + kt.nq != kt.nv:
        raise ValueError(
            "the compiled kinematics needs closure rows + coordinates = tree coordinates"
        )
    col_pos, parity = _column_order(kt)
    ints = {
        "order": kt.order, "parent": kt.parent, "ball": kt.ball, "v_first": kt.v_first,
        "v_count": kt.v_count, "v_rot": kt.v_rot.astype(np.int64),
        "v_chain": kt.v_chain.astype(np.int64), "anc": kt.anc.astype(np.int64).ravel(),
        "cut_parent": kt.cut_parent, "cut_child": kt.cut_child, "row_cut": kt.row_cut,
        "row_rot": kt.row_rot.astype(np.int64), "q_kind": kt.q_kind, "q_index": kt.q_index,
        "q_comp": kt.q_comp, "euler": kt.euler, "act_v": kt.act_v,
        "col_pos": col_pos,
    }  # fmt: skip
    floats = {
        "g_R0": kt.R0, "g_t0": kt.t0, "g_cp": kt.cp, "g_v_axis": kt.v_axis, "g_v_ref": kt.v_ref,
        "g_cut_cp": kt.cut_cp, "g_cut_cc": kt.cut_cc, "g_row_n": kt.row_n, "g_row_m": kt.row_m,
        "g_tol": np.array([tol]), "g_max_step": np.array([max_step]),
    }  # fmt: skip
    head = np.zeros(HEAD, np.int64)
    head[NB], head[NV], head[NBALL], head[NR] = kt.nb, kt.nv, kt.nball, kt.nr
    head[NQ], head[NA], head[MAXIT] = kt.nq, kt.act_v.size, max_iter
    head[SIGN] = int(mech._sign) * parity  # the sign of det with the columns reordered
    parts, o = [], HEAD
    for name, arr in ints.items():
        head[H[name]] = o
        a = np.asarray(arr, np.int64).ravel()
        parts.append(a)
        o += a.size
    fparts, fo = [], 0
    for name, arr in floats.items():
        head[H[name]] = fo
        a = np.asarray(arr, float).ravel()
        fparts.append(a)
        fo += a.size
    idx = np.concatenate([head, *parts]).astype(np.int64)
    geo = np.concatenate(fparts)[None, :].astype(np.float64)
    return np.ascontiguousarray(geo), np.ascontiguousarray(idx)


def _column_order(kt):
    """Where each tree coordinate's column goes in the Newton matrix, and the parity of that
    permutation: the columns that the fewest rows can touch first (a leg's joints before the
    coordinates every loop shares, such as a free platform's), so that partial pivoting stays
    inside a loop's rows and the LU fills in nothing outside the shared columns (Delta: 278 of
    324 factor entries nonzero in the tree's order, 146 reordered, as many as the matrix has;
    the factorisation twice as fast). The structure is that of :func:`_system` with the
    declared coordinates' rows."""
    nv, nr = kt.nv, kt.nr
    anc = np.asarray(kt.anc, bool).reshape(-1, nv)
    pattern = np.zeros((nv, nv), bool)
    for i in range(nr):
        cut = kt.row_cut[i]
        pattern[i] |= anc[kt.cut_child[cut]]
        if kt.cut_parent[cut] >= 0:
            pattern[i] |= anc[kt.cut_parent[cut]]
    for i in range(kt.nq):
        if kt.q_kind[i] == 0:
            pattern[nr + i, kt.q_index[i]] = True
        else:
            pattern[nr + i] |= anc[kt.q_index[i]]
    order = np.argsort(pattern.sum(axis=0), kind="stable")
    col_pos = np.empty(nv, np.int64)
    col_pos[order] = np.arange(nv)
    parity = int(round(np.linalg.det(np.eye(nv)[col_pos])))  # +-1: a permutation
    return col_pos, parity


@njit(cache=True)
def state_size(idx) -> int:
    """Floats of the per-sequence state ``ks`` of :func:`motion` for the packed ``idx``."""
    nb, nv, nball, nq = idx[NB], idx[NV], idx[NBALL], idx[NQ]
    return 1 + nv + 9 * nball + nv * nv + nv + nb * 12 + nv * 6 + _scratch_size(nv, nb) + nq


# scratch offsets: every small array of the kernel is a view of the scratch part of ``ks`` (an
# allocation costs about as much as a Newton step's arithmetic on a small machine); regions of
# functions that are live at the same time do not overlap
SC_POSES, SC_EULER, SC_PHI, SC_CC, SC_TWISTS, SC_AX, SC_BT, SC_NV = (
    0, 48, 90, 102, 114, 132, 135, 153
)  # fmt: skip


@njit(cache=True, inline="always")
def _scratch_size(nv, nb):
    return SC_NV + 5 * nv + 12 * nb


# ------------------------------------------------------------------------------- helpers
@njit(cache=True, inline="always")
def _cross(a0, a1, a2, b0, b1, b2):
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


@njit(cache=True, inline="always")
def _rodrigues(ax, angle, out):
    """out (3, 3) = rotation by ``angle`` about unit ``ax`` (3,)."""
    s, c = math.sin(angle), math.cos(angle)
    t = 1.0 - c
    x, y, z = ax[0], ax[1], ax[2]
    out[0, 0] = c + t * x * x
    out[0, 1] = t * x * y - s * z
    out[0, 2] = t * x * z + s * y
    out[1, 0] = t * x * y + s * z
    out[1, 1] = c + t * y * y
    out[1, 2] = t * y * z - s * x
    out[2, 0] = t * x * z - s * y
    out[2, 1] = t * y * z + s * x
    out[2, 2] = c + t * z * z


@njit(cache=True, inline="always")
def _set3(dst, src):
    """dst (3, 3) = src, as loops (numba's slice assignment is dearer)."""
    for i in range(3):
        for j in range(3):
            dst[i, j] = src[i, j]


@njit(cache=True, inline="always")
def _mat3(A, B, out):
    for i in range(3):
        for j in range(3):
            out[i, j] = A[i, 0] * B[0, j] + A[i, 1] * B[1, j] + A[i, 2] * B[2, j]


# ------------------------------------------------------------------------------ tree
@njit(cache=True)
def _poses(g, ix, x, balls, R, r, S, sc):
    """Body poses R (nb, 3, 3), r (nb, 3) and current screws S (nv, 6) at (x, balls)."""
    nb = ix[NB]
    o = SC_POSES
    Rj = view(sc, o, (3, 3))
    Rk = view(sc, o + 9, (3, 3))
    T = view(sc, o + 18, (3, 3))
    Rp = view(sc, o + 27, (3, 3))
    rp = sc[o + 36 : o + 39]
    dj = sc[o + 39 : o + 42]
    ax = sc[o + 42 : o + 45]
    c = sc[o + 45 : o + 48]
    for oi in range(nb):
        b = ix[ix[O_ORDER] + oi]
        p = ix[ix[O_PARENT] + b]
        for i in range(3):
            rp[i] = 0.0 if p < 0 else r[p, i]
            for j in range(3):
                Rp[i, j] = (1.0 if i == j else 0.0) if p < 0 else R[p, i, j]
        o = ix[G_CP] + 3 * b
        cp0, cp1, cp2 = g[o], g[o + 1], g[o + 2]
        v0 = ix[ix[O_VFIRST] + b]
        nvb = ix[ix[O_VCOUNT] + b]
        kb = ix[ix[O_BALL] + b]
        if kb >= 0:
            for i in range(3):
                for j in range(3):
                    Rj[i, j] = balls[kb, i, j]
            for i in range(3):
                dj[i] = (cp0, cp1, cp2)[i] - (Rj[i, 0] * cp0 + Rj[i, 1] * cp1 + Rj[i, 2] * cp2)
            P0 = rp[0] + Rp[0, 0] * cp0 + Rp[0, 1] * cp1 + Rp[0, 2] * cp2
            P1 = rp[1] + Rp[1, 0] * cp0 + Rp[1, 1] * cp1 + Rp[1, 2] * cp2
            P2 = rp[2] + Rp[2, 0] * cp0 + Rp[2, 1] * cp1 + Rp[2, 2] * cp2
            for i in range(3):
                w0, w1, w2 = Rp[0, i], Rp[1, i], Rp[2, i]
                k = v0 + i
                S[k, 0], S[k, 1], S[k, 2] = w0, w1, w2
                S[k, 3], S[k, 4], S[k, 5] = _cross(P0, P1, P2, w0, w1, w2)
        else:
            for i in range(3):
                dj[i] = 0.0
                for j in range(3):
                    Rj[i, j] = 1.0 if i == j else 0.0
            for i in range(nvb):
                k = v0 + i
                oa = ix[G_VAXIS] + 3 * k
                for m in range(3):
                    ax[m] = Rj[m, 0] * g[oa] + Rj[m, 1] * g[oa + 1] + Rj[m, 2] * g[oa + 2]
                w0 = Rp[0, 0] * ax[0] + Rp[0, 1] * ax[1] + Rp[0, 2] * ax[2]
                w1 = Rp[1, 0] * ax[0] + Rp[1, 1] * ax[1] + Rp[1, 2] * ax[2]
                w2 = Rp[2, 0] * ax[0] + Rp[2, 1] * ax[1] + Rp[2, 2] * ax[2]
                if ix[ix[O_VROT] + k]:
                    for m in range(3):
                        c[m] = Rj[m, 0] * cp0 + Rj[m, 1] * cp1 + Rj[m, 2] * cp2 + dj[m]
                    P0 = rp[0] + Rp[0, 0] * c[0] + Rp[0, 1] * c[1] + Rp[0, 2] * c[2]
                    P1 = rp[1] + Rp[1, 0] * c[0] + Rp[1, 1] * c[1] + Rp[1, 2] * c[2]
                    P2 = rp[2] + Rp[2, 0] * c[0] + Rp[2, 1] * c[1] + Rp[2, 2] * c[2]
                    S[k, 0], S[k, 1], S[k, 2] = w0, w1, w2
                    S[k, 3], S[k, 4], S[k, 5] = _cross(P0, P1, P2, w0, w1, w2)
                    _rodrigues(ax, x[k], Rk)
                    e0, e1, e2 = dj[0] - c[0], dj[1] - c[1], dj[2] - c[2]
                    for m in range(3):
                        dj[m] = Rk[m, 0] * e0 + Rk[m, 1] * e1 + Rk[m, 2] * e2 + c[m]
                    _mat3(Rk, Rj, T)
                    _set3(Rj, T)
                else:
                    S[k, 0], S[k, 1], S[k, 2] = 0.0, 0.0, 0.0
                    S[k, 3], S[k, 4], S[k, 5] = w0, w1, w2
                    for m in range(3):
                        dj[m] += ax[m] * x[k]
        o0 = ix[G_R0] + 9 * b
        ot = ix[G_T0] + 3 * b
        for i in range(3):
            for j in range(3):
                T[i, j] = Rj[i, 0] * g[o0 + j] + Rj[i, 1] * g[o0 + 3 + j] + Rj[i, 2] * g[o0 + 6 + j]
        for i in range(3):
            t = Rj[i, 0] * g[ot] + Rj[i, 1] * g[ot + 1] + Rj[i, 2] * g[ot + 2] + dj[i]
            c[i] = t
        for i in range(3):
            r[b, i] = rp[i] + Rp[i, 0] * c[0] + Rp[i, 1] * c[1] + Rp[i, 2] * c[2]
            for j in range(3):
                R[b, i, j] = Rp[i, 0] * T[0, j] + Rp[i, 1] * T[1, j] + Rp[i, 2] * T[2, j]


@njit(cache=True)
def _euler(Rb, e, phi, Einv, sc):
    """Tait-Bryan angles phi (3,) of Rb = R_e0 R_e1 R_e2, E (w = E phid) into the scratch
    ``sc`` at SC_EULER (3, 3) and its inverse into Einv."""
    i, j, k = e[0], e[1], e[2]
    cyc = (i == 0 and j == 1) or (i == 1 and j == 2) or (i == 2 and j == 0)
    eps = 1.0 if cyc else -1.0
    phi[1] = math.asin(min(1.0, max(-1.0, eps * Rb[i, k])))
    phi[0] = math.atan2(-eps * Rb[j, k], Rb[k, k])
    phi[2] = math.atan2(-eps * Rb[i, j], Rb[i, i])
    o = SC_EULER
    E = view(sc, o, (3, 3))
    A0 = view(sc, o + 9, (3, 3))
    A1 = view(sc, o + 18, (3, 3))
    A01 = view(sc, o + 27, (3, 3))
    ei = sc[o + 36 : o + 39]
    ej = sc[o + 39 : o + 42]
    for m in range(3):
        ei[m] = 0.0
        ej[m] = 0.0
        for m2 in range(3):
            E[m, m2] = 0.0
    ei[i] = 1.0
    ej[j] = 1.0
    _rodrigues(ei, phi[0], A0)
    _rodrigues(ej, phi[1], A1)
    E[i, 0] = 1.0
    for m in range(3):
        E[m, 1] = A0[m, j]
    _mat3(A0, A1, A01)
    for m in range(3):
        E[m, 2] = A01[m, k]
    det = (
        E[0, 0] * (E[1, 1] * E[2, 2] - E[1, 2] * E[2, 1])
        - E[0, 1] * (E[1, 0] * E[2, 2] - E[1, 2] * E[2, 0])
        + E[0, 2] * (E[1, 0] * E[2, 1] - E[1, 1] * E[2, 0])
    )
    for a in range(3):
        for b in range(3):
            a1, a2 = (a + 1) % 3, (a + 2) % 3
            b1, b2 = (b + 1) % 3, (b + 2) % 3
            Einv[b, a] = (E[a1, b1] * E[a2, b2] - E[a1, b2] * E[a2, b1]) / det


@njit(cache=True)
def _row(A, row, coef, S, anc_o, body, nv, cp):
    """A[row, cp[k]] += coef . S[k] for the coordinates k moving ``body`` (-1: none)."""
    if body < 0:
        return
    for k in range(nv):
        if anc_o[body * nv + k]:
            A[row, cp[k]] += coef[0] * S[k, 0] + coef[1] * S[k, 1] + coef[2] * S[k, 2] + coef[
                3
            ] * S[k, 3] + coef[4] * S[k, 4] + coef[5] * S[k, 5]


@njit(cache=True)
def _system(g, ix, x, R, r, S, target, mode, F, A, sc):
    """Residuals F (nv,) and Jacobian A (nv, nv): closure rows, then the coordinate rows of
    ``mode`` (0 declared coordinates q, 1 actuator coordinates); coordinate k's column is
    ``col_pos[k]`` (see :func:`_column_order`; :func:`_solve` undoes it)."""
    nv, nr = ix[NV], ix[NR]
    anc = ix[ix[O_ANC] : ix[O_ANC] + ix[NB] * nv]
    cp = ix[ix[O_COLPOS] : ix[O_COLPOS] + nv]
    for i in range(nr, nv):  # the closure rows are written whole below
        for k in range(nv):
            A[i, k] = 0.0
    cc = sc[SC_CC : SC_CC + 6]  # a coordinate row's coefficients (closure rows: locals)
    for i in range(nr):
        cut = ix[ix[O_ROWCUT] + i]
        p = ix[ix[O_CUTP] + cut]
        ch = ix[ix[O_CUTC] + cut]
        on = ix[G_ROWN] + 3 * i
        om = ix[G_ROWM] + 3 * i
        n0, n1, n2 = g[on], g[on + 1], g[on + 2]
        if p >= 0:
            N0 = R[p, 0, 0] * n0 + R[p, 0, 1] * n1 + R[p, 0, 2] * n2
            N1 = R[p, 1, 0] * n0 + R[p, 1, 1] * n1 + R[p, 1, 2] * n2
            N2 = R[p, 2, 0] * n0 + R[p, 2, 1] * n1 + R[p, 2, 2] * n2
        else:
            N0, N1, N2 = n0, n1, n2
        if ix[ix[O_ROWROT] + i]:
            m0, m1, m2 = g[om], g[om + 1], g[om + 2]
            M0 = R[ch, 0, 0] * m0 + R[ch, 0, 1] * m1 + R[ch, 0, 2] * m2
            M1 = R[ch, 1, 0] * m0 + R[ch, 1, 1] * m1 + R[ch, 1, 2] * m2
            M2 = R[ch, 2, 0] * m0 + R[ch, 2, 1] * m1 + R[ch, 2, 2] * m2
            F[i] = N0 * M0 + N1 * M1 + N2 * M2
            c0, c1, c2 = _cross(M0, M1, M2, N0, N1, N2)
            ca0, ca1, ca2, ca3, ca4, ca5 = c0, c1, c2, 0.0, 0.0, 0.0
            cb0, cb1, cb2, cb3, cb4, cb5 = -c0, -c1, -c2, 0.0, 0.0, 0.0
        else:
            oc, od = ix[G_CUTCP] + 3 * cut, ix[G_CUTCC] + 3 * cut
            a0, a1, a2 = g[oc], g[oc + 1], g[oc + 2]
            if p >= 0:
                Pp0 = r[p, 0] + R[p, 0, 0] * a0 + R[p, 0, 1] * a1 + R[p, 0, 2] * a2
                Pp1 = r[p, 1] + R[p, 1, 0] * a0 + R[p, 1, 1] * a1 + R[p, 1, 2] * a2
                Pp2 = r[p, 2] + R[p, 2, 0] * a0 + R[p, 2, 1] * a1 + R[p, 2, 2] * a2
            else:
                Pp0, Pp1, Pp2 = a0, a1, a2
            b0, b1, b2 = g[od], g[od + 1], g[od + 2]
            Pc0 = r[ch, 0] + R[ch, 0, 0] * b0 + R[ch, 0, 1] * b1 + R[ch, 0, 2] * b2
            Pc1 = r[ch, 1] + R[ch, 1, 0] * b0 + R[ch, 1, 1] * b1 + R[ch, 1, 2] * b2
            Pc2 = r[ch, 2] + R[ch, 2, 0] * b0 + R[ch, 2, 1] * b1 + R[ch, 2, 2] * b2
            D0, D1, D2 = Pc0 - Pp0, Pc1 - Pp1, Pc2 - Pp2
            F[i] = N0 * D0 + N1 * D1 + N2 * D2
            c0, c1, c2 = _cross(Pc0, Pc1, Pc2, N0, N1, N2)
            ca0, ca1, ca2, ca3, ca4, ca5 = c0, c1, c2, N0, N1, N2
            d0, d1, d2 = _cross(N0, N1, N2, D0, D1, D2)
            e0, e1, e2 = _cross(Pp0, Pp1, Pp2, N0, N1, N2)
            cb0, cb1, cb2, cb3, cb4, cb5 = d0 - e0, d1 - e1, d2 - e2, -N0, -N1, -N2
        # the child's (ca) and the parent's (cb) terms in one pass, the child's first as the
        # sum of two passes would add them
        och = ch * nv
        opa = p * nv
        for k in range(nv):
            t = 0.0
            if anc[och + k]:
                t += (
                    ca0 * S[k, 0] + ca1 * S[k, 1] + ca2 * S[k, 2] + ca3 * S[k, 3]
                    + ca4 * S[k, 4] + ca5 * S[k, 5]
                )  # fmt: skip
            if opa >= 0 and anc[opa + k]:
                t += (
                    cb0 * S[k, 0] + cb1 * S[k, 1] + cb2 * S[k, 2] + cb3 * S[k, 3]
                    + cb4 * S[k, 4] + cb5 * S[k, 5]
                )  # fmt: skip
            A[i, cp[k]] = t
    n = ix[NQ] if mode == 0 else ix[NA]
    phi = sc[SC_PHI : SC_PHI + 3]
    Einv = view(sc, SC_PHI + 3, (3, 3))
    e = ix[ix[O_EULER] : ix[O_EULER] + 3]
    euler_of = -1  # the body whose angles phi, Einv hold (two or three rows share them)
    for i in range(n):
        row = nr + i
        if mode == 0:
            kind = ix[ix[O_QKIND] + i]
            idx = ix[ix[O_QINDEX] + i]
            comp = ix[ix[O_QCOMP] + i]
        else:
            kind, idx, comp = 0, ix[ix[O_ACTV] + i], 0
        if kind == 0:
            d = g[ix[G_VREF] + idx] + x[idx] - target[i]
            if ix[ix[O_VROT] + idx]:  # whole turns are the same pose
                d = (d + math.pi) % (2.0 * math.pi) - math.pi
            F[row] = d
            A[row, cp[idx]] += 1.0
            continue
        for m in range(6):
            cc[m] = 0.0
        if kind == 1:
            F[row] = r[idx, comp] - target[i]
            # e_c . v_O + (r x e_c) . w
            ec0 = 1.0 if comp == 0 else 0.0
            ec1 = 1.0 if comp == 1 else 0.0
            ec2 = 1.0 if comp == 2 else 0.0
            cc[0], cc[1], cc[2] = _cross(r[idx, 0], r[idx, 1], r[idx, 2], ec0, ec1, ec2)
            cc[3 + comp] = 1.0
        else:
            if idx != euler_of:
                _euler(R[idx], e, phi, Einv, sc)
                euler_of = idx
            d = phi[comp] - target[i]
            F[row] = (d + math.pi) % (2.0 * math.pi) - math.pi
            cc[0], cc[1], cc[2] = Einv[comp, 0], Einv[comp, 1], Einv[comp, 2]
        _row(A, row, cc, S, anc, idx, nv, cp)


@njit(cache=True)
def _twists(ix, S, xd, xdd, V, Acc, with_xdd, sc):
    """Body twists V and spatial accelerations Acc (nb, 6) (xdd ignored unless with_xdd)."""
    nb = ix[NB]
    Vc = sc[SC_TWISTS : SC_TWISTS + 6]
    Vp = sc[SC_TWISTS + 6 : SC_TWISTS + 12]
    Ab = sc[SC_TWISTS + 12 : SC_TWISTS + 18]
    for oi in range(nb):
        b = ix[ix[O_ORDER] + oi]
        p = ix[ix[O_PARENT] + b]
        for m in range(6):
            Vc[m] = 0.0 if p < 0 else V[p, m]
            Vp[m] = Vc[m]
            Ab[m] = 0.0 if p < 0 else Acc[p, m]
        v0 = ix[ix[O_VFIRST] + b]
        for i in range(ix[ix[O_VCOUNT] + b]):
            k = v0 + i
            ch = ix[ix[O_VCHAIN] + k]
            w0, w1, w2 = (Vc[0], Vc[1], Vc[2]) if ch else (Vp[0], Vp[1], Vp[2])
            u0, u1, u2 = (Vc[3], Vc[4], Vc[5]) if ch else (Vp[3], Vp[4], Vp[5])
            s0, s1, s2, s3, s4, s5 = S[k, 0], S[k, 1], S[k, 2], S[k, 3], S[k, 4], S[k, 5]
            a0, a1, a2 = _cross(w0, w1, w2, s0, s1, s2)
            b0, b1, b2 = _cross(w0, w1, w2, s3, s4, s5)
            c0, c1, c2 = _cross(u0, u1, u2, s0, s1, s2)
            q = xd[k]
            Ab[0] += a0 * q
            Ab[1] += a1 * q
            Ab[2] += a2 * q
            Ab[3] += (b0 + c0) * q
            Ab[4] += (b1 + c1) * q
            Ab[5] += (b2 + c2) * q
            if with_xdd:
                for m in range(6):
                    Ab[m] += S[k, m] * xdd[k]
            for m in range(6):
                Vc[m] += S[k, m] * q
        for m in range(6):
            V[b, m] = Vc[m]
            Acc[b, m] = Ab[m]


@njit(cache=True)
def _bias(g, ix, R, r, V, Acc, b, sc):
    """Second derivatives of the closure rows b[:nr] and of the declared coordinate rows
    b[nr:] for the twists V and spatial accelerations Acc (the velocity-product part)."""
    nr = ix[NR]
    for i in range(nr):
        cut = ix[ix[O_ROWCUT] + i]
        p = ix[ix[O_CUTP] + cut]
        ch = ix[ix[O_CUTC] + cut]
        on = ix[G_ROWN] + 3 * i
        n0, n1, n2 = g[on], g[on + 1], g[on + 2]
        if p >= 0:
            N0 = R[p, 0, 0] * n0 + R[p, 0, 1] * n1 + R[p, 0, 2] * n2
            N1 = R[p, 1, 0] * n0 + R[p, 1, 1] * n1 + R[p, 1, 2] * n2
            N2 = R[p, 2, 0] * n0 + R[p, 2, 1] * n1 + R[p, 2, 2] * n2
            wp0, wp1, wp2 = V[p, 0], V[p, 1], V[p, 2]
            dp0, dp1, dp2 = Acc[p, 0], Acc[p, 1], Acc[p, 2]
        else:
            N0, N1, N2 = n0, n1, n2
            wp0 = wp1 = wp2 = dp0 = dp1 = dp2 = 0.0
        Nd0, Nd1, Nd2 = _cross(wp0, wp1, wp2, N0, N1, N2)
        x0, x1, x2 = _cross(dp0, dp1, dp2, N0, N1, N2)
        y0, y1, y2 = _cross(wp0, wp1, wp2, Nd0, Nd1, Nd2)
        Ndd0, Ndd1, Ndd2 = x0 + y0, x1 + y1, x2 + y2
        wc0, wc1, wc2 = V[ch, 0], V[ch, 1], V[ch, 2]
        dc0, dc1, dc2 = Acc[ch, 0], Acc[ch, 1], Acc[ch, 2]
        if ix[ix[O_ROWROT] + i]:
            om = ix[G_ROWM] + 3 * i
            m0, m1, m2 = g[om], g[om + 1], g[om + 2]
            M0 = R[ch, 0, 0] * m0 + R[ch, 0, 1] * m1 + R[ch, 0, 2] * m2
            M1 = R[ch, 1, 0] * m0 + R[ch, 1, 1] * m1 + R[ch, 1, 2] * m2
            M2 = R[ch, 2, 0] * m0 + R[ch, 2, 1] * m1 + R[ch, 2, 2] * m2
            Md0, Md1, Md2 = _cross(wc0, wc1, wc2, M0, M1, M2)
            x0, x1, x2 = _cross(dc0, dc1, dc2, M0, M1, M2)
            y0, y1, y2 = _cross(wc0, wc1, wc2, Md0, Md1, Md2)
            b[i] = (
                Ndd0 * M0 + Ndd1 * M1 + Ndd2 * M2
                + 2.0 * (Nd0 * Md0 + Nd1 * Md1 + Nd2 * Md2)
                + N0 * (x0 + y0) + N1 * (x1 + y1) + N2 * (x2 + y2)
            )  # fmt: skip
        else:
            oc, od = ix[G_CUTCP] + 3 * cut, ix[G_CUTCC] + 3 * cut
            a0, a1, a2 = g[oc], g[oc + 1], g[oc + 2]
            if p >= 0:
                P0 = r[p, 0] + R[p, 0, 0] * a0 + R[p, 0, 1] * a1 + R[p, 0, 2] * a2
                P1 = r[p, 1] + R[p, 1, 0] * a0 + R[p, 1, 1] * a1 + R[p, 1, 2] * a2
                P2 = r[p, 2] + R[p, 2, 0] * a0 + R[p, 2, 1] * a1 + R[p, 2, 2] * a2
                t0, t1, t2 = _cross(wp0, wp1, wp2, P0, P1, P2)
                vP0, vP1, vP2 = V[p, 3] + t0, V[p, 4] + t1, V[p, 5] + t2
                t0, t1, t2 = _cross(dp0, dp1, dp2, P0, P1, P2)
                u0, u1, u2 = _cross(wp0, wp1, wp2, vP0, vP1, vP2)
                aP0, aP1, aP2 = Acc[p, 3] + t0 + u0, Acc[p, 4] + t1 + u1, Acc[p, 5] + t2 + u2
            else:
                P0, P1, P2 = a0, a1, a2
                vP0 = vP1 = vP2 = aP0 = aP1 = aP2 = 0.0
            c0, c1, c2 = g[od], g[od + 1], g[od + 2]
            Q0 = r[ch, 0] + R[ch, 0, 0] * c0 + R[ch, 0, 1] * c1 + R[ch, 0, 2] * c2
            Q1 = r[ch, 1] + R[ch, 1, 0] * c0 + R[ch, 1, 1] * c1 + R[ch, 1, 2] * c2
            Q2 = r[ch, 2] + R[ch, 2, 0] * c0 + R[ch, 2, 1] * c1 + R[ch, 2, 2] * c2
            t0, t1, t2 = _cross(wc0, wc1, wc2, Q0, Q1, Q2)
            vQ0, vQ1, vQ2 = V[ch, 3] + t0, V[ch, 4] + t1, V[ch, 5] + t2
            t0, t1, t2 = _cross(dc0, dc1, dc2, Q0, Q1, Q2)
            u0, u1, u2 = _cross(wc0, wc1, wc2, vQ0, vQ1, vQ2)
            aQ0, aQ1, aQ2 = Acc[ch, 3] + t0 + u0, Acc[ch, 4] + t1 + u1, Acc[ch, 5] + t2 + u2
            D0, D1, D2 = Q0 - P0, Q1 - P1, Q2 - P2
            E0, E1, E2 = vQ0 - vP0, vQ1 - vP1, vQ2 - vP2
            G0, G1, G2 = aQ0 - aP0, aQ1 - aP1, aQ2 - aP2
            b[i] = (
                Ndd0 * D0 + Ndd1 * D1 + Ndd2 * D2
                + 2.0 * (Nd0 * E0 + Nd1 * E1 + Nd2 * E2)
                + N0 * G0 + N1 * G1 + N2 * G2
            )  # fmt: skip
    phi = sc[SC_PHI : SC_PHI + 3]
    Einv = view(sc, SC_PHI + 3, (3, 3))
    e = ix[ix[O_EULER] : ix[O_EULER] + 3]
    euler_of = -1  # the body whose wd - Ed phid (r0, r1, r2) and Einv are held
    r0 = r1 = r2 = 0.0
    for i in range(ix[NQ]):
        kind = ix[ix[O_QKIND] + i]
        idx = ix[ix[O_QINDEX] + i]
        comp = ix[ix[O_QCOMP] + i]
        w0, w1, w2 = V[idx, 0], V[idx, 1], V[idx, 2]
        if kind == 0:
            b[nr + i] = 0.0
        elif kind == 1:  # classical acceleration of the origin
            t0, t1, t2 = _cross(w0, w1, w2, r[idx, 0], r[idx, 1], r[idx, 2])
            v0, v1, v2 = V[idx, 3] + t0, V[idx, 4] + t1, V[idx, 5] + t2
            t0, t1, t2 = _cross(Acc[idx, 0], Acc[idx, 1], Acc[idx, 2], r[idx, 0], r[idx, 1],
                                r[idx, 2])  # fmt: skip
            u0, u1, u2 = _cross(w0, w1, w2, v0, v1, v2)
            b[nr + i] = (Acc[idx, 3] + t0 + u0, Acc[idx, 4] + t1 + u1, Acc[idx, 5] + t2 + u2)[
                comp
            ]
        else:  # phidd = E^-1 (wd - Ed phid), once per body
            if idx == euler_of:
                b[nr + i] = Einv[comp, 0] * r0 + Einv[comp, 1] * r1 + Einv[comp, 2] * r2
                continue
            euler_of = idx
            _euler(R[idx], e, phi, Einv, sc)
            E = view(sc, SC_EULER, (3, 3))
            pd0 = Einv[0, 0] * w0 + Einv[0, 1] * w1 + Einv[0, 2] * w2
            pd1 = Einv[1, 0] * w0 + Einv[1, 1] * w1 + Einv[1, 2] * w2
            pd2 = Einv[2, 0] * w0 + Einv[2, 1] * w1 + Einv[2, 2] * w2
            # Ed phid = (pd0 e0) x e1 pd1 + (pd0 e0 + pd1 e1) x e2 pd2 (e_k the columns of E)
            x0, x1, x2 = _cross(pd0 * E[0, 0], pd0 * E[1, 0], pd0 * E[2, 0], E[0, 1], E[1, 1],
                                E[2, 1])  # fmt: skip
            s0 = pd0 * E[0, 0] + pd1 * E[0, 1]
            s1 = pd0 * E[1, 0] + pd1 * E[1, 1]
            s2 = pd0 * E[2, 0] + pd1 * E[2, 1]
            y0, y1, y2 = _cross(s0, s1, s2, E[0, 2], E[1, 2], E[2, 2])
            r0 = Acc[idx, 0] - (x0 * pd1 + y0 * pd2)
            r1 = Acc[idx, 1] - (x1 * pd1 + y1 * pd2)
            r2 = Acc[idx, 2] - (x2 * pd1 + y2 * pd2)
            b[nr + i] = Einv[comp, 0] * r0 + Einv[comp, 1] * r1 + Einv[comp, 2] * r2


# ------------------------------------------------------------------------------ state
@njit(cache=True, inline="always")
def _views(ix, ks):
    nb, nv, nball = ix[NB], ix[NV], ix[NBALL]
    o = 1
    x = ks[o : o + nv]
    o += nv
    balls = view(ks, o, (nball, 3, 3))
    o += 9 * nball
    LU = view(ks, o, (nv, nv))
    o += nv * nv
    piv = ks[o : o + nv]
    o += nv
    R = view(ks, o, (nb, 3, 3))
    o += 9 * nb
    r = view(ks, o, (nb, 3))
    o += 3 * nb
    S = view(ks, o, (nv, 6))
    return x, balls, LU, piv, R, r, S


@njit(cache=True, inline="always")
def _scratch(ix, ks):
    """The scratch part of ``ks`` (after S, before the previous q)."""
    nb, nv, nball = ix[NB], ix[NV], ix[NBALL]
    o = 1 + nv + 9 * nball + nv * nv + nv + 12 * nb + 6 * nv
    return ks[o : o + _scratch_size(nv, nb)]


@njit(cache=True, inline="always")
def _q_prev(ix, ks):
    n = ix[NQ]
    return ks[ks.size - n :]


@njit(cache=True)
def _expm(d0, d1, d2, out, ax):
    th = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if th < 1e-300:
        ax[0], ax[1], ax[2] = 1.0, 0.0, 0.0
    else:
        ax[0], ax[1], ax[2] = d0 / th, d1 / th, d2 / th
    _rodrigues(ax, th, out)


@njit(cache=True)
def _apply(ix, x, balls, dx, scale, B, T, ax):
    """x += scale dx, the balls turned by exp([scale dx]x) (their entries of x stay 0)."""
    nv = ix[NV]
    for k in range(nv):
        x[k] += scale * dx[k]
    for b in range(ix[NB]):
        kb = ix[ix[O_BALL] + b]
        if kb < 0:
            continue
        v0 = ix[ix[O_VFIRST] + b]
        _expm(scale * dx[v0], scale * dx[v0 + 1], scale * dx[v0 + 2], B, ax)
        for m in range(3):
            x[v0 + m] = 0.0
        _mat3(B, balls[kb], T)
        _set3(balls[kb], T)


@njit(cache=True)
def _solve(ix, LU, piv, b, sc):
    """b <- the tree-coordinate solution of A x = b, A as :func:`_system` assembles it."""
    nv = ix[NV]
    lu_solve(LU, piv, b, nv)
    tmp = sc[_scratch_size(nv, ix[NB]) - nv :]
    o = ix[O_COLPOS]
    for k in range(nv):
        tmp[k] = b[ix[o + k]]
    for k in range(nv):
        b[k] = tmp[k]


@njit(cache=True)
def positions(geo, idx, q, ks):
    """Newton on the loop closure for the declared coordinates q, warm-started from ``ks``
    (``ks[0] = 0``: from the reference, and then the assembly mode must be the reference's;
    warm-started, the branch is followed by continuation as in the numpy code); on success
    ``ks`` holds the configuration, the LU factors of the Newton matrix and the body poses.
    Returns (status, steps)."""
    g = geo[0]
    ix = idx
    nv, nball = ix[NV], ix[NBALL]
    x, balls, LU, piv, R, r, S = _views(ix, ks)
    qp = _q_prev(ix, ks)
    nr = ix[NR]
    for i in range(ix[NQ]):
        if not math.isfinite(q[i]):  # never a pose, and never a poisoned warm start
            ks[0] = 0.0
            return 1, 0
    cold = ks[0] == 0.0
    sc = _scratch(ix, ks)
    F = sc[SC_NV : SC_NV + nv]
    dx = sc[SC_NV + nv : SC_NV + 2 * nv]
    B = view(sc, SC_BT, (3, 3))
    T = view(sc, SC_BT + 9, (3, 3))
    ax = sc[SC_AX : SC_AX + 3]
    if cold:
        for k in range(nv):
            x[k] = 0.0
        for kb in range(nball):
            for i in range(3):
                for j in range(3):
                    balls[kb, i, j] = 1.0 if i == j else 0.0
    else:  # first-order predictor with the last factorisation: A dx = [0; q - q_prev]
        for i in range(nr):
            dx[i] = 0.0
        for i in range(ix[NQ]):
            d = q[i] - qp[i]
            if ix[ix[O_QKIND] + i] == 2 or (
                ix[ix[O_QKIND] + i] == 0 and ix[ix[O_VROT] + ix[ix[O_QINDEX] + i]]
            ):
                d = (d + math.pi) % (2.0 * math.pi) - math.pi
            dx[nr + i] = d
        _solve(ix, LU, piv, dx, sc)
        _apply(ix, x, balls, dx, 1.0, B, T, ax)
    tol, max_step = g[ix[G_TOL]], g[ix[G_MAXSTEP]]
    steps = 0
    status = 1
    for it in range(ix[MAXIT] + 1):
        _poses(g, ix, x, balls, R, r, S, sc)
        _system(g, ix, x, R, r, S, q, 0, F, LU, sc)
        err = 0.0
        for i in range(nv):
            fi = abs(F[i])
            if fi > err or fi != fi:  # a NaN residual sticks (max() would drop it)
                err = fi
        sign, small = lu_factor(LU, piv, nv)
        if not (small > 1e-14):
            ks[0] = 0.0
            return 2, it
        if err < tol:
            status = 0
            steps = it
            break
        big = 0.0
        for i in range(nv):
            dx[i] = -F[i]
        _solve(ix, LU, piv, dx, sc)
        for i in range(nv):
            big = max(big, abs(dx[i]))
        scale = min(1.0, max_step / max(big, 1e-300))
        _apply(ix, x, balls, dx, scale, B, T, ax)
    if status != 0:
        ks[0] = 0.0
        return 1, ix[MAXIT]
    if cold and sign != ix[SIGN]:  # warm-started: the branch is followed by continuation
        ks[0] = 0.0
        return 3, steps
    ks[0] = 1.0
    for i in range(ix[NQ]):
        qp[i] = q[i]
    return 0, steps


@njit(cache=True)
def motion(geo, idx, q, qd, qdd, Rm, r, v, a, w, wd, ks):
    """Every body's motion for one sample into Rm (nb, 3, 3), r, v, a, w, wd (nb, 3) [base
    frame, SI]; ``ks`` (:func:`state_size`) carries the warm start between calls. Returns the
    status (0 ok, see :data:`STATUS`)."""
    g = geo[0]
    ix = idx
    nb, nv, nr = ix[NB], ix[NV], ix[NR]
    status, _ = positions(geo, idx, q, ks)
    if status != 0:
        return status
    _, _, LU, piv, R, rr, S = _views(ix, ks)
    sc = _scratch(ix, ks)
    o = SC_NV + 2 * nv
    xd = sc[o : o + nv]
    xdd = sc[o + nv : o + 2 * nv]
    for i in range(nv):
        xd[i] = 0.0
    for i in range(ix[NQ]):
        xd[nr + i] = qd[i]
    _solve(ix, LU, piv, xd, sc)
    o = SC_NV + 4 * nv
    V = view(sc, o, (nb, 6))
    Acc = view(sc, o + 6 * nb, (nb, 6))
    _twists(ix, S, xd, xdd, V, Acc, False, sc)
    _bias(g, ix, R, rr, V, Acc, xdd, sc)
    for i in range(nr):
        xdd[i] = -xdd[i]
    for i in range(ix[NQ]):
        xdd[nr + i] = qdd[i] - xdd[nr + i]
    _solve(ix, LU, piv, xdd, sc)
    _twists(ix, S, xd, xdd, V, Acc, True, sc)
    for b in range(nb):
        w0, w1, w2 = V[b, 0], V[b, 1], V[b, 2]
        p0, p1, p2 = rr[b, 0], rr[b, 1], rr[b, 2]
        t0, t1, t2 = _cross(w0, w1, w2, p0, p1, p2)
        v0, v1, v2 = V[b, 3] + t0, V[b, 4] + t1, V[b, 5] + t2
        t0, t1, t2 = _cross(Acc[b, 0], Acc[b, 1], Acc[b, 2], p0, p1, p2)
        u0, u1, u2 = _cross(w0, w1, w2, v0, v1, v2)
        for i in range(3):
            r[b, i] = rr[b, i]
            w[b, i] = V[b, i]
            wd[b, i] = Acc[b, i]
            for j in range(3):
                Rm[b, i, j] = R[b, i, j]
        v[b, 0], v[b, 1], v[b, 2] = v0, v1, v2
        a[b, 0], a[b, 1], a[b, 2] = Acc[b, 3] + t0 + u0, Acc[b, 4] + t1 + u1, Acc[b, 5] + t2 + u2
    return 0


@njit(cache=True)
def com_jacobian(geo, idx, q, body, Jcom, ks):
    """Every body's COM Jacobian Jcom (nb, 6, nq) at the configuration of the last
    :func:`motion` call (in ``ks``): column j is (v_com, w) at qd = e_j [m/s, rad/s per unit
    of qd_j]; ``body`` (nb, 13) as the lowered model (COM in columns 1-3, body frame)."""
    ix = idx
    nb, nv, nr, nq = ix[NB], ix[NV], ix[NR], ix[NQ]
    _, _, LU, piv, R, rr, S = _views(ix, ks)
    sc = _scratch(ix, ks)
    xd = sc[SC_NV + 2 * nv : SC_NV + 3 * nv]
    anc = ix[ix[O_ANC] : ix[O_ANC] + nb * nv]
    for col in range(nq):
        for i in range(nv):
            xd[i] = 0.0
        xd[nr + col] = 1.0
        _solve(ix, LU, piv, xd, sc)
        for b in range(nb):
            V0 = V1 = V2 = V3 = V4 = V5 = 0.0
            for k in range(nv):
                if anc[b * nv + k]:
                    V0 += S[k, 0] * xd[k]
                    V1 += S[k, 1] * xd[k]
                    V2 += S[k, 2] * xd[k]
                    V3 += S[k, 3] * xd[k]
                    V4 += S[k, 4] * xd[k]
                    V5 += S[k, 5] * xd[k]
            c0, c1, c2 = body[b, 1], body[b, 2], body[b, 3]
            P0 = rr[b, 0] + R[b, 0, 0] * c0 + R[b, 0, 1] * c1 + R[b, 0, 2] * c2
            P1 = rr[b, 1] + R[b, 1, 0] * c0 + R[b, 1, 1] * c1 + R[b, 1, 2] * c2
            P2 = rr[b, 2] + R[b, 2, 0] * c0 + R[b, 2, 1] * c1 + R[b, 2, 2] * c2
            t0, t1, t2 = _cross(V0, V1, V2, P0, P1, P2)
            Jcom[b, 0, col] = V3 + t0
            Jcom[b, 1, col] = V4 + t1
            Jcom[b, 2, col] = V5 + t2
            Jcom[b, 3, col] = V0
            Jcom[b, 4, col] = V1
            Jcom[b, 5, col] = V2


@njit(cache=True)
def _inv_cond_bound(A, n, piv, col):
    """A lower bound of the inverse condition number of A[:n, :n] with its columns scaled to
    unit norm (the singularity measure): sigma_max <= sqrt(n) (unit columns) and sigma_min >=
    1 / ||A^-1||_F. A is overwritten by its LU factors. Returns (bound, det sign); (0, 0) where
    the LU meets a zero pivot."""
    for k in range(n):
        s = 0.0
        for i in range(n):
            s += A[i, k] * A[i, k]
        s = 1.0 / max(math.sqrt(s), 1e-300)
        for i in range(n):
            A[i, k] *= s
    sign, small = lu_factor(A, piv, n)
    if sign == 0.0 or not (small > 0.0):
        return 0.0, 0.0
    fro = 0.0
    for j in range(n):
        for i in range(n):
            col[i] = 1.0 if i == j else 0.0
        lu_solve(A, piv, col, n)
        for i in range(n):
            fro += col[i] * col[i]
    if not (fro < np.inf):
        return 0.0, sign
    return 1.0 / (math.sqrt(n) * math.sqrt(fro)), sign


@njit(cache=True, nrt=True)
def screen(geo, idx, Q, stroke_v, stroke_lo, stroke_hi, angle_v, angle_max, cone_i, cone_f,
           threshold, margin, flags):  # fmt: skip
    """flags (C, K) = True where the state Q[c, k] (nq,) may be past a stroke, joint angle or
    cone limit, near the singularity ``threshold`` of the measure, or not solved like the
    numpy path (no convergence, another assembly mode): a conservative screen, False only
    where every limit holds with ``margin`` [m or rad] to spare and the bound of
    :func:`_inv_cond_bound` is above twice the threshold. Each controller's states are
    solved in sequence, warm-started from the previous one.

    ``cone_i`` (n, 3): parent body (-1 ground), child body, 1 for two cone axes or 0 for a
    ball's rotation; ``cone_f`` (n, 16): parent axis (3), child axis (3), R0 (9), limit [rad]."""
    g = geo[0]
    ix = idx
    nv = ix[NV]
    C, K = Q.shape[0], Q.shape[1]
    ks = np.zeros(state_size(idx))
    M = np.zeros((nv, nv))
    F = np.zeros(nv)
    piv = np.zeros(nv)
    col = np.zeros(nv)
    zero = np.zeros(max(ix[NQ], ix[NA]))
    square_b = ix[NR] + ix[NA] == nv
    sc = _scratch(ix, ks)
    for c in range(C):
        ks[0] = 0.0
        for k in range(K):
            status, _ = positions(geo, idx, Q[c, k], ks)
            if status != 0:
                flags[c, k] = True
                continue
            x, _, _, _, R, r, S = _views(ix, ks)
            bad = False
            for i in range(stroke_v.size):
                v = g[ix[G_VREF] + stroke_v[i]] + x[stroke_v[i]]
                if not (v > stroke_lo[i] + margin and v < stroke_hi[i] - margin):
                    bad = True
            for i in range(angle_v.size):
                v = g[ix[G_VREF] + angle_v[i]] + x[angle_v[i]]
                if not (abs(v) < angle_max[i] - margin):
                    bad = True
            for i in range(cone_i.shape[0]):
                p, ch = cone_i[i, 0], cone_i[i, 1]
                cf = cone_f[i]
                if cone_i[i, 2] != 0:
                    a0, a1, a2 = cf[0], cf[1], cf[2]
                    if p >= 0:
                        a0, a1, a2 = (
                            R[p, 0, 0] * cf[0] + R[p, 0, 1] * cf[1] + R[p, 0, 2] * cf[2],
                            R[p, 1, 0] * cf[0] + R[p, 1, 1] * cf[1] + R[p, 1, 2] * cf[2],
                            R[p, 2, 0] * cf[0] + R[p, 2, 1] * cf[1] + R[p, 2, 2] * cf[2],
                        )  # fmt: skip
                    b0 = R[ch, 0, 0] * cf[3] + R[ch, 0, 1] * cf[4] + R[ch, 0, 2] * cf[5]
                    b1 = R[ch, 1, 0] * cf[3] + R[ch, 1, 1] * cf[4] + R[ch, 1, 2] * cf[5]
                    b2 = R[ch, 2, 0] * cf[3] + R[ch, 2, 1] * cf[4] + R[ch, 2, 2] * cf[5]
                    c0, c1, c2 = _cross(a0, a1, a2, b0, b1, b2)
                    ang = math.atan2(
                        math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), a0 * b0 + a1 * b1 + a2 * b2
                    )
                else:  # E = Rp^T Rc R0^T
                    E = M[:3, :3]
                    for u in range(3):
                        for w in range(3):
                            acc = 0.0
                            for m in range(3):
                                rc_R0t = (
                                    R[ch, m, 0] * cf[6 + 3 * w] + R[ch, m, 1] * cf[7 + 3 * w]
                                    + R[ch, m, 2] * cf[8 + 3 * w]
                                )  # fmt: skip
                                rp = R[p, m, u] if p >= 0 else (1.0 if m == u else 0.0)
                                acc += rp * rc_R0t
                            E[u, w] = acc
                    s0, s1, s2 = E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]
                    ang = math.atan2(
                        0.5 * math.sqrt(s0 * s0 + s1 * s1 + s2 * s2),
                        0.5 * (E[0, 0] + E[1, 1] + E[2, 2] - 1.0),
                    )
                if not (ang < cf[15] - margin):
                    bad = True
            if not bad:  # the inverse and the forward problem's Jacobians
                _system(g, ix, x, R, r, S, zero, 0, F, M, sc)
                bound, sign = _inv_cond_bound(M, nv, piv, col)
                if not (bound > 2.0 * threshold) or sign != ix[SIGN]:
                    bad = True
                elif square_b:
                    _system(g, ix, x, R, r, S, zero, 1, F, M, sc)
                    bound, _ = _inv_cond_bound(M, nv, piv, col)
                    if not (bound > 2.0 * threshold):
                        bad = True
            flags[c, k] = bad
    return flags
