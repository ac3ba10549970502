import numpy as np
import pytest

from pkmdyn import (
    InputError,
    LimitError,
    SingularityError,
    from_csv,
    mechanism_for,
    paper_circle,
)


def _write(path, header, rows):
    path.write_text(",".join(header) + "\n" + "\n".join(",".join(map(str, r)) for r in rows) + "\n")
    return path


def _circle_rows(n=60, z=1.2, r=0.4):
    t = np.linspace(0, 1, n)
    return t, np.column_stack(
        [t, r * np.cos(2 * np.pi * t), r * np.sin(2 * np.pi * t), np.full(n, z)]
    )


def test_circle_exact_derivatives(model):
    tr = paper_circle(model, dt=1e-3)
    assert tr.t.size == 1001 and tr.t[-1] == pytest.approx(1.0)
    mech = mechanism_for(model)
    k = mech.inverse(tr.q, tr.qd, tr.qdd)
    w = 2 * np.pi
    np.testing.assert_allclose(k.pd[:, 1], 0.4 * w * np.cos(w * tr.t), atol=1e-13)
    np.testing.assert_allclose(k.pdd[:, 0], -0.4 * w**2 * np.cos(w * tr.t), atol=1e-12)


def test_csv_xyz_spline_matches_exact(model, tmp_path):
    t, rows = _circle_rows(n=401)
    tr = from_csv(_write(tmp_path / "c.csv", ["t", "x", "y", "z"], rows), model)
    exact = paper_circle(model, dt=1 / 400)
    inner = slice(20, -20)  # spline end effects
    np.testing.assert_allclose(tr.q[inner], exact.q[inner], atol=1e-12)
    np.testing.assert_allclose(tr.qd[inner], exact.qd[inner], atol=1e-6)
    np.testing.assert_allclose(tr.qdd[inner], exact.qdd[inner], atol=1e-3)


def test_csv_q_with_derivative_columns(model, tmp_path):
    exact = paper_circle(model, dt=0.01)
    cols = [
        "t",
        "alpha",
        "beta",
        "l4",
        "alpha_dot",
        "beta_dot",
        "l4_dot",
        "alpha_ddot",
        "beta_ddot",
        "l4_ddot",
    ]
    rows = np.column_stack([exact.t, exact.q, exact.qd, exact.qdd])
    tr = from_csv(_write(tmp_path / "q.csv", cols, rows), model)
    np.testing.assert_allclose(tr.qdd, exact.qdd, atol=0)


def test_missing_columns(model, tmp_path):
    t, rows = _circle_rows()
    p = _write(tmp_path / "m.csv", ["t", "x", "y"], rows[:, :3])
    with pytest.raises(InputError, match=r"m\.csv: missing columns: need 'x,y,z'"):
        from_csv(p, model)
    p = _write(tmp_path / "m2.csv", ["time", "x", "y", "z"], rows)
    with pytest.raises(InputError, match="missing column 't'"):
        from_csv(p, model)


def test_nan_and_inf(model, tmp_path):
    t, rows = _circle_rows()
    rows[7, 2] = np.nan
    with pytest.raises(InputError, match=r"column 'y', sample 7 \(t = 0\.1186.* not finite"):
        from_csv(_write(tmp_path / "n.csv", ["t", "x", "y", "z"], rows), model)
    t, rows = _circle_rows()
    rows[3, 3] = np.inf
    with pytest.raises(InputError, match="column 'z', sample 3.*not finite"):
        from_csv(_write(tmp_path / "i.csv", ["t", "x", "y", "z"], rows), model)


def test_non_monotonic_and_repeated_time(model, tmp_path):
    t, rows = _circle_rows()
    rows[10, 0] = rows[9, 0]
    with pytest.raises(InputError, match=r"column 't', sample 10 .*repeated time"):
        from_csv(_write(tmp_path / "r.csv", ["t", "x", "y", "z"], rows), model)
    t, rows = _circle_rows()
    rows[20, 0] = rows[18, 0]
    with pytest.raises(InputError, match=r"sample 20 .*decreasing time"):
        from_csv(_write(tmp_path / "d.csv", ["t", "x", "y", "z"], rows), model)


def test_not_a_number(model, tmp_path):
    p = tmp_path / "x.csv"
    p.write_text("t,x,y,z\n0,0.4,0,1.2\n0.1,abc,0,1.2\n")
    with pytest.raises(InputError, match="column 'x', sample 1: 'abc' is not a number"):
        from_csv(p, model)


def test_unreachable_stroke_limit(model, tmp_path):
    t, rows = _circle_rows(z=1.2)
    rows[30:, 3] = 1.9  # far below the strokes: a jump the limbs cannot follow
    with pytest.raises(
        LimitError,
        match=r"u\.csv: sample 30 \(t = 0\.5084.*joint P1: stroke l1 "
        r"= .* m outside \[0\.95, 1\.6\] m",
    ):
        from_csv(_write(tmp_path / "u.csv", ["t", "x", "y", "z"], rows), model)


def test_central_stroke_limit(model):
    with pytest.raises(LimitError, match=r"joint P4: stroke l4 = 1\.52.* outside \[0\.9, 1\.5\]"):
        paper_circle(model, centre=(0, 0, 1.52), radius=0.01)


def test_joint_angle_limit(model):
    mech = mechanism_for(model)
    k = mech.inverse([[0.0, 0.0, 1.4], [0.8, 0.0, 1.4]])
    with pytest.raises(
        LimitError,
        match=r"sample 1 \(t = 0\.5 s\): joint U4: angle 45\.84 deg "
        "exceeds 45 deg",
    ):
        mech.check_limits(k, np.array([0.0, 0.5]))


def test_singular_pose(model):
    mech = mechanism_for(model)
    with pytest.raises(SingularityError, match="sample 0: platform centre at the U4 centre"):
        mech.from_position([[0.0, 0.0, 0.0]])


def test_forward_kinematics_unreachable(model):
    from pkmdyn import ConvergenceError

    mech = mechanism_for(model)
    with pytest.raises((ConvergenceError, SingularityError), match="sample 0"):
        mech.forward([[0.2, 3.0, 0.2]])


def test_bad_circle_parameters(model):
    with pytest.raises(InputError, match=r"paper circle: dt must be a finite number > 0 s"):
        paper_circle(model, dt=0.0)
