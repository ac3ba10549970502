"""Sweeps and workspace maps on Dask (pkmdyn.studies.sweep) and the Parquet edge (io.parquet).

Independent checks: the sweep's numbers against a direct inverse_dynamics on the unmodified
preset (the preset's own mu_c is a grid point), the map's frictionless actuator forces against
the joint-space equation J^T tau0 = M qdd + h + g - Q_ext, its conditioning against the
mechanism's singularity measure. Resumption is checked by the counts run_sweep returns.
"""

from __future__ import annotations

import json
import textwrap

import numpy as np
import pytest

pytest.importorskip("dask", reason="sweeps need dask (pip install 'dask[distributed]')")
pytest.importorskip("distributed", reason="sweeps need dask.distributed")
pytest.importorskip("pyarrow", reason="sweep results are Parquet files (pip install pyarrow)")

import pkmdyn
from pkmdyn.errors import InputError
from pkmdyn.io.parquet import read_parquet, table_schema, write_parquet
from pkmdyn.studies.sweep import evaluate_point, load_sweep, run_sweep
from pkmdyn.table import Table

MU = [0.04, 0.08, 0.12, 0.16]  # 0.12 is the lomp preset's value on every joint


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    # ":0": the scheduler's HTTP server on a free port (with None it still takes 8787, and a
    # cluster of the other test worker holding it gave a "Port 8787 is already in use" warning)
    c = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0")
    yield c
    c.close()


def test_parquet_round_trip_and_table_schema(tmp_path):
    tb = Table()
    tb.add("id", np.array(["a", "b"], dtype=object), "-", "point id")
    tb.add("force", np.array([1.5, np.nan]), "N", "actuator force")
    tb.add("n", np.array([3, 4]), "-", "iterations")
    path = write_parquet(tmp_path / "t.parquet", tb)
    back = read_parquet(path)
    assert back.names == tb.names
    assert back.guide == tb.guide
    assert list(back["id"]) == ["a", "b"]
    np.testing.assert_array_equal(back["force"], tb["force"])
    assert back["n"].dtype.kind == "i"
    schema = table_schema(tb, primary_key="id")
    assert [f["type"] for f in schema["fields"]] == ["string", "number", "integer"]
    assert schema["fields"][1]["unit"] == "N" and "[N]" in schema["fields"][1]["description"]
    assert not list(tmp_path.glob(".*tmp"))  # atomic write left no temporary file
    with pytest.raises(InputError, match="no such Parquet file"):
        read_parquet(tmp_path / "missing.parquet")


def test_grid_sweep_resumes_and_matches_direct_dynamics(tmp_path, cluster):
    spec = _write(
        tmp_path,
        "mu.toml",
        f"""
        model = "lomp"
        dt = 0.02
        [grid]
        "joints.*.friction.mu_c" = {MU}
        """,
    )
    out = tmp_path / "out"
    run = run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=False)
    assert (run.points, run.computed, run.skipped, run.failed) == (4, 4, 0, 0)
    tb = read_parquet(out / "sweep.parquet")
    assert len(tb) == 4
    for col in (
        "point_id",
        "joints.*.friction.mu_c",
        "peak_tau_N",
        "rms_tau_N",
        "peak_tau_frictionless_N",
        "friction_share",
        "friction_energy_J",
        "iterations",
        "status",
    ):
        assert col in tb.names
    assert len(set(tb["point_id"])) == 4
    np.testing.assert_array_equal(tb["joints.*.friction.mu_c"], MU)
    assert list(tb["status"]) == ["ok"] * 4
    peak = tb["peak_tau_N"]
    assert np.all(np.diff(peak) > 1.0), peak  # peak |tau| grows with mu_c (by > 1 N a step)
    assert np.all(np.diff(tb["friction_share"]) > 0)
    assert np.all(np.diff(tb["friction_energy_J"]) > 0)
    # mu_c does not enter the frictionless solve
    np.testing.assert_allclose(tb["peak_tau_frictionless_N"], tb["peak_tau_frictionless_N"][0])

    # the preset's own value: the sweep point equals a direct computation (rel 1e-9)
    m = pkmdyn.load_model("lomp")
    tr = pkmdyn.default_path(m, dt=0.02)
    r = pkmdyn.inverse_dynamics(m, tr.q, tr.qd, tr.qdd, wrench_ext=m.wrench_ext)
    r0 = pkmdyn.inverse_dynamics(m, tr.q, tr.qd, tr.qdd, wrench_ext=m.wrench_ext, friction=False)
    k = MU.index(0.12)
    T = tr.t[-1] - tr.t[0]
    rms = max(np.sqrt(np.trapezoid(r.tau[:, i] ** 2, tr.t) / T) for i in range(3))
    share = np.abs(r.tau - r0.tau).max() / np.abs(r.tau).max()
    np.testing.assert_allclose(peak[k], np.abs(r.tau).max(), rtol=1e-9)
    np.testing.assert_allclose(tb["rms_tau_N"][k], rms, rtol=1e-9)
    np.testing.assert_allclose(tb["friction_share"][k], share, rtol=1e-9)
    assert tb["iterations"][k] == r.iterations.max()

    schema = json.loads((out / "sweep.schema.json").read_text())
    assert [f["name"] for f in schema["fields"]] == list(tb.names)
    units = {f["name"]: f["unit"] for f in schema["fields"]}
    assert units["peak_tau_N"] == "N" and units["friction_energy_J"] == "J"
    assert schema["primaryKey"] == "point_id"
    assert (out / "sweep_1d.png").stat().st_size > 10_000

    # a rerun computes nothing; deleting one point file recomputes only that point
    again = run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=False)
    assert (again.computed, again.skipped) == (0, 4)
    (out / "points" / f"{tb['point_id'][2]}.parquet").unlink()
    part = run_sweep(spec, out, scheduler=cluster.scheduler_address, progress=False)
    assert (part.computed, part.skipped) == (1, 3)
    np.testing.assert_array_equal(read_parquet(out / "sweep.parquet")["peak_tau_N"], peak)


def test_map_on_default_local_cluster(tmp_path):
    """A 3 x 3 pose map of the 3-PRS on the default 2-worker LocalCluster (scheduler=None)."""
    spec = _write(
        tmp_path,
        "map.toml",
        """
        model = "prs3"
        [map]
        velocity = [0.05, 0.0, 0.0]  # m/s, rad/s, rad/s
        [map.axes]
        z = [0.42, 0.45, 0.48]
        alpha = { start = -0.05, stop = 0.05, num = 3 }
        beta = 0.0
        """,
    )
    run = run_sweep(spec, tmp_path / "out", n_workers=2, progress=False)
    assert (run.points, run.computed, run.failed) == (9, 9, 0)
    tb = run.table
    q = np.column_stack([tb["z"], tb["alpha"], tb["beta"]])
    np.testing.assert_allclose(tb["alpha"][:3], [-0.05, 0.0, 0.05])
    m = pkmdyn.load_model("prs3")
    mech = pkmdyn.mechanism_for(m)
    np.testing.assert_allclose(tb["conditioning"], mech.singularity_measure(q), rtol=1e-12)
    # frictionless forces from the joint-space equation with qdd = 0 (independent of the
    # reaction solver): J^T tau0 = h + g - Q_ext
    qd = np.tile([0.05, 0.0, 0.0], (9, 1))
    js = pkmdyn.joint_space(m, q, qd, wrench_ext=m.wrench_ext)
    tau0 = np.column_stack([tb[f"tau0_{a}_N"] for a in m.actuators])
    lhs = np.einsum("nak,na->nk", js.J, tau0)
    rhs = js.h + js.g - js.Q_ext
    np.testing.assert_allclose(lhs, rhs, rtol=1e-8, atol=1e-8 * np.abs(rhs).max())
    assert np.all(tb["friction_share"] > 0)  # the slider velocity makes friction act
    assert (tmp_path / "out" / "map_2d.png").is_file()


def test_unknown_key_names_file_and_key(tmp_path):
    spec = _write(
        tmp_path,
        "bad.toml",
        """
        model = "lomp"
        [grid]
        "joints.*.friction.mu_c" = [0.1]
        [grid_options]
        workers = 3
        """,
    )
    with pytest.raises(InputError) as err:
        load_sweep(spec)
    msg = str(err.value)
    assert "\n" not in msg and "bad.toml" in msg and "grid_options" in msg
    assert "unknown field" in msg


@pytest.mark.parametrize(
    ("param", "value", "needle"),
    [
        ("joints.U9.friction.mu_c", 0.1, "joints.U9"),  # no such joint
        ("joints.U1.friction.mu_c", -0.1, "mu_c"),  # the model schema rejects it
        ("joints.*.friction.color", 1.0, "color"),  # no such field
    ],
)
def test_bad_parameter_names_file_and_field(tmp_path, param, value, needle):
    spec = _write(tmp_path, "p.toml", f'model = "lomp"\n[grid]\n"{param}" = [{value}]\n')
    with pytest.raises(InputError) as err:
        load_sweep(spec)
    msg = str(err.value)
    assert "\n" not in msg and "p.toml" in msg and needle in msg, msg


def test_random_plan_is_reproducible_and_parameters_apply(tmp_path):
    spec = _write(
        tmp_path,
        "r.toml",
        """
        model = "lomp"
        dt = 0.05
        [random]
        n = 5
        seed = 7
        [random.ranges]
        "bodies.platform.mass" = [40.0, 80.0]
        speed_scale = [0.5, 2.0]
        """,
    )
    a, b = load_sweep(spec), load_sweep(spec)
    assert a.ids == b.ids and len(set(a.ids)) == 5
    masses = [p["bodies.platform.mass"] for p in a.points]
    assert all(40.0 <= x <= 80.0 for x in masses)
    # speed scale s: duration / s, and the point's model has the platform mass asked for
    from pkmdyn.studies.sweep import _point_model

    model, s = _point_model(a.context, a.points[0])
    assert model.body("platform").mass == pytest.approx(masses[0], rel=1e-12)
    row = evaluate_point(a.context, a.points[0], a.guide, a.ids[0])
    assert row["status"] == "ok"
    assert row["duration_s"] == pytest.approx(1.0 / s, rel=1e-12)


def test_example_sweep_file_is_valid():
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "sweep_friction.toml"
    plan = load_sweep(example)
    assert plan.mode == "grid" and len(plan) == 6 * 3
    assert plan.parameters == ("joints.*.friction.mu_c", "speed_scale")
