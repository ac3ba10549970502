"""The compiled generic kinematics kernel against its numpy oracle, on every machine written in
the generic form (the presets without code, and lomp and stewart in the generic form).

Tolerances: body motion 1e-12 (SI, absolute, scaled by 1 + |value|), COM Jacobians 1e-12;
sequential warm starts as the compiled backend runs them.
"""

import tomllib
from importlib import resources

import numpy as np
import pytest

from pkmdyn.dynamics.reference import _com_jacobian, _stack_unit_velocities
from pkmdyn.errors import ConvergenceError, LimitError, SingularityError
from pkmdyn.mechanisms import default_path, mechanism_for
from pkmdyn.mechanisms.generic import Generic
from pkmdyn.mechanisms.generic import kernel as K
from pkmdyn.model import build_model, load_model, preset_names
from pkmdyn.solver.compiled import lower


def _generic(name):
    text = resources.files("pkmdyn.model.presets").joinpath(f"{name}.toml").read_text()
    data = tomllib.loads(text)
    data["mechanism"] = "generic"
    return build_model(data, f"preset:{name}")


@pytest.fixture(scope="module", params=preset_names())
def case(request):
    name = request.param
    model = _generic(name)
    mech = Generic(model)
    tr = default_path(load_model(name))
    k = np.linspace(0, tr.t.size - 1, 40).round().astype(int)
    return model, mech, tr.q[k], tr.qd[k], tr.qdd[k]


def _buffers(nb):
    return np.zeros((nb, 3, 3)), *(np.zeros((nb, 3)) for _ in range(5))


def test_kernel_equals_numpy(case):
    model, mech, q, qd, qdd = case
    ref = mech.inverse(q, qd, qdd).bodies
    geo, idx = K.params(mech)
    ks = np.zeros(K.state_size(idx))
    out = _buffers(model.topology.nb)
    for i in range(q.shape[0]):
        assert K.motion(geo, idx, q[i], qd[i], qdd[i], *out, ks) == 0
        for got, f in zip(out, ("R", "r", "v", "a", "w", "wd"), strict=True):
            want = getattr(ref, f)[i]
            assert np.abs(got - want).max() <= 1e-12 * (1.0 + np.abs(want).max()), (i, f)


def test_kernel_com_jacobian_equals_numpy(case):
    model, mech, q, qd, qdd = case
    geo, idx = K.params(mech)
    ks = np.zeros(K.state_size(idx))
    out = _buffers(model.topology.nb)
    body = lower(model).body
    n = q.shape[1]
    for i in (0, q.shape[0] // 2):
        K.motion(geo, idx, q[i], qd[i], 0 * qdd[i], *out, ks)
        J = np.zeros((model.topology.nb, 6, n))
        K.com_jacobian(geo, idx, q[i], body, J, ks)
        qs, qds = _stack_unit_velocities(q[i : i + 1])
        bm = mech.inverse(qs, qds, np.zeros_like(qs)).bodies
        want = _com_jacobian(model, bm, 1, n)[0]
        assert np.abs(J - want).max() <= 1e-12 * (1.0 + np.abs(want).max())


def test_kernel_reports_an_unreachable_pose():
    mech = mechanism_for(load_model("fivebar"))
    geo, idx = K.params(mech)
    ks = np.zeros(K.state_size(idx))
    status = K.motion(geo, idx, np.array([0.0, 2.0]), np.zeros(2), np.zeros(2),
                      *_buffers(4), ks)  # fmt: skip
    assert status in (1, 2)  # no convergence, or singular on the way: never a pose
    assert ks[0] == 0.0  # the warm start is dropped


def test_kernel_cold_start_keeps_the_reference_branch():
    """From the reference, a far pose either converges on the reference's assembly mode (the
    numpy oracle, which checks the determinant's sign against the reference, finds the same
    pose) or is refused with a status, never a pose of another branch."""
    mech = mechanism_for(load_model("fivebar"))
    geo, idx = K.params(mech)
    for target in ([0.0, -0.05], [0.3, 0.1], [-0.2, 0.5]):
        ks = np.zeros(K.state_size(idx))
        out = _buffers(4)
        q = np.array(target)
        status = K.motion(geo, idx, q, np.zeros(2), np.zeros(2), *out, ks)
        if status == 0:
            ref = mech.inverse(q[None]).bodies
            assert np.abs(out[0] - ref.R[0]).max() < 1e-10
            assert np.abs(out[1] - ref.r[0]).max() < 1e-10
        else:
            assert status in (1, 2, 3)


def test_inv_cond_bound_is_a_lower_bound_within_n():
    """The screen's bound of the singularity measure: 1 / (sqrt(n) ||A^-1||_F) of the
    column-scaled matrix lies in [measure / n, measure] (SVD), on random matrices from well to
    badly conditioned (to 1e-9 plus the round-off of both, 1e-14 over the measure); ~0 for
    a singular one."""
    from pkmdyn.mechanisms.generic import _inv_cond

    rng = np.random.default_rng(4)
    for n in (2, 5, 18):
        for decades in (0, 4, 8, 12):
            U, _ = np.linalg.qr(rng.normal(size=(n, n)))
            V, _ = np.linalg.qr(rng.normal(size=(n, n)))
            A = U @ np.diag(np.logspace(0, -decades, n)) @ V * rng.uniform(0.1, 10, n)
            want = _inv_cond(A[None])[0]
            got, sign = K._inv_cond_bound(A.copy(), n, np.zeros(n), np.zeros(n))
            tol = 1e-9 + 1e-14 / want  # both carry round-off of ~eps times the condition
            assert want / n * (1 - tol) <= got <= want * (1 + tol), (n, decades)
            assert sign == np.sign(np.linalg.det(A))
    A = rng.normal(size=(4, 4))
    A[:, 3] = A[:, 0]
    assert K._inv_cond_bound(A, 4, np.zeros(4), np.zeros(4))[0] < 1e-14


def _refusal(mech, q):
    """The error check_limits(inverse(q)) raises for the state q, or None."""
    try:
        mech.check_limits(mech.inverse(q[None]), None, source="test")
    except (LimitError, SingularityError, ConvergenceError) as e:
        return type(e)
    return None


def test_screen_flags_every_state_the_exact_check_refuses(case):
    """Generic.screen_limits never clears a state that check_limits (numpy) refuses, on
    sequences along the path and ramping away from it past a limit and on until the machine
    cannot follow; and it clears the whole path (a useful screen, not one that flags
    everything)."""
    model, mech, q, _, _ = case
    span = np.ptp(q, axis=0) + np.abs(q).max(axis=0) + 1e-3
    ramp = 3.0 * np.linspace(0.0, 1.0, q.shape[0])[:, None] ** 3
    alt = np.array([1.0, -1.0] * 3)[: q.shape[1]]
    seqs = np.stack([q, q + ramp * span, q - ramp * span[::-1], q + ramp * span * alt])
    flags = mech.screen_limits(seqs)
    assert not flags[0].any()
    why = [[_refusal(mech, x) for x in s] for s in seqs]
    refused = np.array([[w is not None for w in s] for s in why])
    # the ramps leave the workspace past a limit (and then where the machine cannot follow)
    assert any(LimitError in s for s in why)
    assert not (refused & ~flags).any(), np.argwhere(refused & ~flags)
    # a margin or threshold larger than the machine flags everything it touches
    if mech._limits["stroke_v"].size or mech._limits["angle_v"].size or mech._limits["cones"]:
        assert mech.screen_limits(seqs[:1], margin=1e3).all()
    assert mech.screen_limits(seqs[:1], threshold=1.0).all()


def test_column_order_factors_the_oracle_matrix_with_less_fill(case):
    """The kernel's Newton matrix has its columns reordered (kernel._column_order): a
    permutation whose parity is folded into the reference sign, and its LU factors in ``ks``
    after a call are those of the numpy oracle's Newton matrix with the columns so reordered
    (P_rows A_tree P_cols = L U to 1e-12), with no more nonzeros than the tree order gives, and
    none at all beyond the matrix's own on the Delta (its legs meet only at the platform)."""
    import scipy.linalg as sla

    from pkmdyn.mechanisms.generic import closure as C

    model, mech, q, qd, qdd = case
    geo, idx = K.params(mech)
    nv = int(idx[K.NV])
    cp = idx[idx[K.O_COLPOS] : idx[K.O_COLPOS] + nv]
    assert sorted(cp) == list(range(nv))
    P = np.zeros((nv, nv))
    P[np.arange(nv), cp] = 1.0  # tree coordinate k -> column cp[k]
    assert idx[K.SIGN] == int(mech._sign) * round(np.linalg.det(P))
    ks = np.zeros(K.state_size(idx))
    assert K.motion(geo, idx, q[0], qd[0], qdd[0], *_buffers(model.topology.nb), ks) == 0
    x, balls, LU, piv, *_ = K._views(idx, ks)
    st = C.poses(mech.kt, x[None].copy(), balls[None].copy())
    _, A = C.system(mech.kt, mech.rows, st, q[:1])
    A = A[0] @ P
    PA = A.copy()
    for k in range(nv):
        PA[[k, int(piv[k])]] = PA[[int(piv[k]), k]]
    L, U = np.tril(LU, -1) + np.eye(nv), np.triu(LU)
    np.testing.assert_allclose(L @ U, PA, rtol=0, atol=1e-12 * np.abs(A).max())
    nnz = np.count_nonzero(LU)  # the factor skips zero multipliers: exact zeros stay
    assert nnz <= np.count_nonzero(sla.lu_factor(A @ P.T)[0])
    if model.name == "delta":
        assert nnz <= np.count_nonzero(A)
