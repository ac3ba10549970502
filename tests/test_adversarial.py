"""What pkmdyn refuses, and why (issue 18, round two): one test per class of adversarial input.

Symlinked output folders, killed runs' locks, sweeps as transactions, self-contradicting
trajectory files, the model serialiser's round trip, raw exceptions and recorded options. Each
case states what a wrong implementation would do, so that each test can fail.
"""

from __future__ import annotations

import dataclasses
import errno
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import tomllib
from importlib import resources

import numpy as np
import pytest

import pkmdyn

# ------------------------------------------------------------------ helpers
from conftest import cli
from pkmdyn import InputError, ModelError, PkmdynError
from pkmdyn.io import read_trajectory
from pkmdyn.io.outputs import OutputError, locked_folder, output_folder
from pkmdyn.model import preset_names


def one_line_error(code, err, *needles, status=2):
    assert code == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err


#: a helper process holding the lock of the folder argv[1] until killed
HOLD_LOCK = """
import sys, time
from pkmdyn.io.outputs import locked_folder
with locked_folder(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(120)
"""


def hold_lock(folder):
    p = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(folder)], stdout=subprocess.PIPE, text=True
    )
    assert p.stdout.readline().strip() == "locked"
    return p


def leftovers(*folders):
    """pkmdyn's hidden lock, temporary and old entries left in ``folders``."""
    return sorted(p.name for f in folders for p in f.iterdir() if ".pkmdyn-" in p.name)


# ------------------------------------------------------------------ 1. symlinked --out


@pytest.mark.parametrize("case", ["user_files", "earlier_run", "dangling", "other_folder"])
def test_out_symlink_is_written_through(case, tmp_path):
    """The link stays a link; the run lands in its target; the user's files stay there."""
    real = tmp_path / ("elsewhere" if case == "other_folder" else "") / "real"
    link = tmp_path / "link"
    if case != "dangling":
        real.mkdir(parents=True)
        (real / "notes.txt").write_text("the user's own file")
    if case == "earlier_run":
        with output_folder(real) as o:
            (o.path / "a.csv").write_text("t\n0\n")
            (o.path / "old_only.csv").write_text("t\n0\n")
        (real / "notes.txt").write_text("the user's own file")
    link.symlink_to(real, target_is_directory=True)
    with output_folder(link, info={"command": "test"}) as o:
        (o.path / "a.csv").write_text("t\n0\n1\n")
    assert link.is_symlink() and os.readlink(link) == str(real)
    names = sorted(p.name for p in real.iterdir())
    want = ["a.csv", "manifest.json"] + ([] if case == "dangling" else ["notes.txt"])
    assert names == want
    if case != "dangling":
        assert (real / "notes.txt").read_text() == "the user's own file"
    assert (real / "a.csv").read_text() == "t\n0\n1\n"
    assert leftovers(tmp_path, real.parent) == []


def test_out_symlink_failed_run_keeps_the_target(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (real / "notes.txt").write_text("mine")
    link = tmp_path / "link"
    link.symlink_to(real)
    with pytest.raises(OutputError, match="disk full"):
        with output_folder(link) as o:
            (o.path / "a.csv").write_text("half")
            raise OSError(errno.ENOSPC, "No space left on device")
    assert link.is_symlink() and sorted(p.name for p in real.iterdir()) == ["notes.txt"]
    assert leftovers(tmp_path) == []


def test_cli_out_symlink(tmp_path, capsys):
    real = tmp_path / "real"
    real.mkdir()
    (real / "gains.toml").write_text("kp = [1, 2, 3]\n")
    (tmp_path / "link").symlink_to(real)
    code, _, err = cli(capsys, "kinematics", "--dt", "0.05", "--out", tmp_path / "link")
    assert code == 0, err
    assert (tmp_path / "link").is_symlink()
    assert {"gains.toml", "kinematics.csv", "manifest.json"} <= {p.name for p in real.iterdir()}


# ------------------------------------------------------------------ 2. locks


def test_live_lock_refuses_and_a_killed_holder_is_recovered(tmp_path, capsys):
    target = tmp_path / "run"
    holder = hold_lock(target)
    try:
        with pytest.raises(OutputError, match=rf"in use by another pkmdyn run \(pid {holder.pid}"):
            with output_folder(target):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    code, _, err = cli(capsys, "kinematics", "--dt", "0.05", "--out", target)
    assert code == 0, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("note: recovered the stale lock"), err
    assert f"pid {holder.pid}" in err
    assert leftovers(tmp_path) == []


def test_lock_of_a_reused_pid_does_not_block(tmp_path):
    """A lock file naming a live but unrelated process (a reused pid) holds no OS lock."""
    other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        (tmp_path / ".run.pkmdyn-lock").write_text(f"{other.pid} {time.time():.0f}\n")
        with output_folder(tmp_path / "run") as o:
            (o.path / "x.txt").write_text("x")
    finally:
        other.kill()
        other.wait()
    assert (tmp_path / "run" / "x.txt").is_file()
    assert leftovers(tmp_path) == []


def test_sigkill_of_dynamics_then_next_run_succeeds(tmp_path):
    target = tmp_path / "dyn"
    cmd = [sys.executable, "-m", "pkmdyn.cli", "dynamics", "--out", str(target)]
    p = subprocess.Popen(cmd + ["--dt", "0.00005"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.time() + 60
    while not list(tmp_path.glob(".dyn.pkmdyn-tmp-*")) and time.time() < deadline:
        time.sleep(0.05)
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert (tmp_path / ".dyn.pkmdyn-lock").exists()  # left behind by the killed run
    q = subprocess.run(cmd + ["--dt", "0.05"], capture_output=True, text=True, timeout=300)
    assert q.returncode == 0, q.stderr
    assert q.stderr.startswith("note: recovered the stale lock"), q.stderr
    assert (target / "manifest.json").is_file()
    assert leftovers(tmp_path) == []


def _snapshot(folder):
    """{name: bytes} of every file in ``folder`` (recursively)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def test_sigkill_of_paper_then_next_run_recovers_and_never_mixes(tmp_path):
    """``paper`` killed by SIGKILL while it writes: the folder keeps the earlier run byte for
    byte, the stale lock is recovered (and said so) by the next run, which replaces the folder
    as a whole (its manifest lists exactly the files it holds)."""
    target = tmp_path / "study"
    cmd = [sys.executable, "-m", "pkmdyn.cli", "paper", "--out", str(target)]
    small = ["--dt", "0.05", "--control-duration", "0.01"]
    first = subprocess.run(cmd + small, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    before = _snapshot(target)
    p = subprocess.Popen(
        cmd + ["--dt", "0.002", "--control-duration", "0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.time() + 60
    while not list(tmp_path.glob(".study.pkmdyn-tmp-*")) and time.time() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # well inside the run: it holds the lock and has written some files
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGKILL)
    p.wait()
    assert (tmp_path / ".study.pkmdyn-lock").exists()  # left behind by the killed run
    assert _snapshot(target) == before  # nothing of the killed run reached the folder
    again = subprocess.run(
        cmd + ["--dt", "0.04", "--control-duration", "0.01"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert again.returncode == 0, again.stderr
    assert again.stderr.startswith("note: recovered the stale lock"), again.stderr
    assert f"pid {p.pid}" in again.stderr
    after = _snapshot(target)
    man = json.loads(after["manifest.json"])
    assert {f["file"] for f in man["files"]} == set(after) - {"manifest.json"}
    assert man["run"] != json.loads(before["manifest.json"])["run"]  # the new run's record
    assert after["dynamics.csv"] != before["dynamics.csv"]  # and its outputs (dt 0.04 s)
    assert leftovers(tmp_path) == []


# ------------------------------------------------------------------ 3. sweep as a transaction


@pytest.fixture(scope="module")
def client():
    pytest.importorskip("distributed")
    pytest.importorskip("pyarrow")
    from distributed import Client, LocalCluster

    cluster = LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=":0"
    )  # ":0": a free port for the scheduler's HTTP server, not 8787 (see test_sweep.py)
    with Client(cluster) as c:
        yield c
    cluster.close()


def _sweep_file(tmp_path, mu=(0.06, 0.12)):
    p = tmp_path / f"s{len(mu)}.toml"
    p.write_text(
        textwrap.dedent(
            f"""
            model = "lomp"
            dt = 0.05
            [grid]
            "joints.*.friction.mu_c" = {list(mu)}
            """
        )
    )
    return p


def test_sweep_writes_a_manifest_and_refuses_a_concurrent_sweep(tmp_path, client, capsys):
    from pkmdyn.studies.sweep import run_sweep

    out = tmp_path / "out"
    run = run_sweep(_sweep_file(tmp_path), out, scheduler=client, progress=False)
    assert run.computed == 2
    man = json.loads((out / "manifest.json").read_text())
    files = {f["file"] for f in man["files"]}
    assert "sweep.parquet" in files and sum(f.startswith("points/") for f in files) == 2
    assert man["run"]["command"] == "sweep"
    holder = hold_lock(out)  # a different sweep running into the same folder
    try:
        with pytest.raises(OutputError, match="in use by another pkmdyn run"):
            run_sweep(_sweep_file(tmp_path, (0.2, 0.3, 0.4)), out, scheduler=client)
        spec = _sweep_file(tmp_path, (0.2, 0.3, 0.4))
        code, _, err = cli(capsys, "sweep", spec, "--out", out)
        one_line_error(code, err, "in use by another pkmdyn run", f"pid {holder.pid}")
    finally:
        holder.kill()
        holder.wait()
    assert len(list((out / "points").glob("*.parquet"))) == 2  # nothing of the refused sweep


@pytest.mark.parametrize("where", ["point", "combined"])
def test_sweep_disk_full_never_looks_finished(where, tmp_path, client, monkeypatch):
    from pkmdyn.io import parquet
    from pkmdyn.studies.sweep import run_sweep

    real_write = parquet.write_parquet

    def full(path, table):
        hit = path.parent.name == "points" if where == "point" else path.name == "sweep.parquet"
        if hit:
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        return real_write(path, table)

    out = tmp_path / "out"
    monkeypatch.setattr(parquet, "write_parquet", full)
    with pytest.raises(OutputError, match="disk full") as ex:
        run_sweep(_sweep_file(tmp_path), out, scheduler=client, progress=False)
    assert "\n" not in str(ex.value)
    assert not (out / "manifest.json").exists() and not (out / "sweep.parquet").exists()
    assert leftovers(tmp_path, out) == []
    # the finished points are kept; a rerun with space completes and resumes
    monkeypatch.setattr(parquet, "write_parquet", real_write)
    run = run_sweep(_sweep_file(tmp_path), out, scheduler=client, progress=False)
    assert run.computed == (2 if where == "point" else 0)
    assert (out / "manifest.json").is_file()


# ------------------------------------------------------------------ 4. trajectory files


def _q_file(path, model, *, header=None, scale=None, bump=None, bom=False, dt=5e-3):
    """The default path of ``model`` in q with exact _dot and _ddot columns, optionally
    corrupted: ``scale`` = (suffix, factor) on one derivative column, ``bump`` = (column, k)."""
    mech = pkmdyn.mechanism_for(model)
    tr = pkmdyn.default_path(model, dt=dt)
    names = list(mech.coordinates)
    cols = {"t": tr.t}
    for i, n in enumerate(names):
        cols[n] = tr.q[:, i]
        cols[n + "_dot"] = tr.qd[:, i].copy()
        cols[n + "_ddot"] = tr.qdd[:, i].copy()
    if scale is not None:
        cols[names[0] + scale[0]] *= scale[1]
    if bump is not None:
        c, k = bump
        cols[c][k] += 1.0
    head = header or list(cols)
    data = np.column_stack([cols[h] for h in cols])
    text = ",".join(head) + "\n" + "\n".join(",".join(f"{v:.17g}" for v in r) for r in data)
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + (text + "\n").encode())
    return tr


@pytest.mark.parametrize(
    "case, needles",
    [
        ("duplicate", ["column 'alpha' is named twice", "columns 2 and 5"]),
        ("dot_10x", ["column 'alpha_dot', sample", "contradicts the positions 'alpha'"]),
        ("ddot_10x", ["column 'alpha_ddot', sample", "tolerance"]),
        ("bump_at_49", ["column 'beta_dot', sample 49 ", "(t = 0.245 s)"]),
        ("partial", ["alpha_dot, beta_dot without l4_dot", "give every '_dot' column"]),
        ("latin1", ["line 1, byte", "not UTF-8 text"]),
    ],
)
def test_self_contradicting_trajectory_files(case, needles, tmp_path, model, capsys):
    f = tmp_path / "traj.csv"
    if case == "duplicate":
        _q_file(f, model)
        head = f.read_text().splitlines()[0].split(",")
        head[4] = "alpha"  # alpha_dot's column now also says 'alpha'
        f.write_text("\n".join([",".join(head)] + f.read_text().splitlines()[1:]) + "\n")
    elif case == "dot_10x":
        _q_file(f, model, scale=("_dot", 10.0))
    elif case == "ddot_10x":
        _q_file(f, model, scale=("_ddot", 10.0))
    elif case == "bump_at_49":
        _q_file(f, model, bump=("beta_dot", 49))
    elif case == "partial":
        _q_file(f, model)
        lines = f.read_text().splitlines()
        head = lines[0].split(",")
        drop = head.index("l4_dot")
        f.write_text(
            "\n".join(",".join(x for i, x in enumerate(r.split(",")) if i != drop) for r in lines)
        )
    elif case == "latin1":
        _q_file(f, model)
        f.write_bytes(f.read_bytes().replace(b"t,", "t\xe9,".encode("latin-1"), 1))
    with pytest.raises(InputError) as ex:
        read_trajectory(f, model)
    msg = str(ex.value)
    assert msg.startswith(str(f)) and "\n" not in msg
    for n in needles:
        assert n in msg, msg
    code, _, err = cli(capsys, "dynamics", "--trajectory", f, "--out", tmp_path / "o")
    one_line_error(code, err, str(f))


def test_consistent_derivative_columns_and_bom_are_accepted(tmp_path, model):
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    tr = _q_file(plain, model)
    _q_file(bom, model, bom=True)
    a, b = read_trajectory(plain, model), read_trajectory(bom, model)
    for x in ("t", "q", "qd", "qdd"):
        np.testing.assert_array_equal(getattr(a, x), getattr(b, x))
    np.testing.assert_allclose(a.qdd, tr.qdd, rtol=0, atol=1e-12)  # the file's columns, used
    assert a.params["derivative_columns"]["checked"] is True


# ------------------------------------------------------------------ 5. serialiser round trip


def _preset_data(name):
    text = resources.files("pkmdyn.model.presets").joinpath(f"{name}.toml").read_text()
    return tomllib.loads(text)


def _variant(name, law):
    """Preset data with every friction table set to ``law`` (plus bearings and motors)."""
    d = _preset_data(name)
    for j in d["joints"]:
        f = j.get("friction")
        if f is None:
            continue
        if law == "stribeck":
            f.update(law="stribeck", mu_s=1.4 * f["mu_c"] + 0.01, v_s=0.0123)
        elif law == "lugre":
            f.update(law="lugre", mu_s=1.3 * f["mu_c"] + 0.01, v_s=0.007, sigma0=3.1e4, sigma1=7.7)
        elif law == "per_axis" and j["type"] == "spherical":
            f["mode"] = "per_axis"
        elif law == "transverse" and j["type"] == "prismatic":
            f.update(load="transverse", moment_spacing=0.123)
        elif law == "screw" and j["type"] == "prismatic":
            f["screw"] = {"radius": 0.0171, "lead": 0.0093}
        j["bearing"] = {"C_N": 12345.6, "kind": "roller"}
        if j.get("actuated"):
            j["motor"] = {"torque_max_Nm": 9.1, "torque_rms_Nm": 3.3, "efficiency": 0.87}
        j.setdefault("limits", {})["angle_max_deg"] = 37.3
    d["defaults"] = {"trajectory": d.get("defaults", {}).get("trajectory"), "dt": 2.5e-3}
    d["control"] = d.get("control") or {}
    return d


def _same(a, b, where="model"):
    """Every dataclass field of ``a`` equals ``b``'s (arrays exactly), recursively."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            if f.name in ("source", "topology"):
                continue
            _same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif hasattr(a, "items"):
        assert dict(a).keys() == dict(b).keys(), where
        for k in a:
            _same(a[k], b[k], f"{where}.{k}")
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


@pytest.mark.parametrize("law", ["coulomb_viscous", "stribeck", "lugre", "per_axis",
                                 "transverse", "screw"])  # fmt: skip
@pytest.mark.parametrize("preset", preset_names())
def test_every_model_field_survives_the_json_round_trip(preset, law, tmp_path):
    from pkmdyn.model import build_model, model_to_json

    m = build_model(_variant(preset, law), f"{preset}+{law}")
    f = tmp_path / "model.json"
    f.write_text(model_to_json(m))
    back = pkmdyn.load_model(f)
    _same(m, back)
    assert back.source == str(f)
    if law == "lugre":
        assert {j.friction.sigma0 for j in back.joints if j.friction} == {3.1e4}


def test_model_show_json_file_loads_and_edits_are_checked(tmp_path, capsys):
    code, out, err = cli(capsys, "model", "show", "lomp", "--json")
    assert code == 0, err
    f = tmp_path / "lomp.json"
    f.write_text(out)
    _same(pkmdyn.load_model("lomp"), pkmdyn.load_model(f))
    d = json.loads(out)
    d["bodies"][0]["mass_kg"] += 1.0  # edited beside its parts: refused, not ignored
    f.write_text(json.dumps(d))
    with pytest.raises(ModelError, match=r"bodies\[0\]\(housing1\)\.mass_kg.*disagrees"):
        pkmdyn.load_model(f)


# ------------------------------------------------------------------ 6. raw exceptions


@pytest.mark.parametrize("kind", ["model", "sweep", "gains", "plant"])
def test_deeply_nested_toml_is_one_line(kind, tmp_path, capsys):
    f = tmp_path / f"{kind}.toml"
    f.write_text("a = " + "[" * 3000 + "]" * 3000 + "\n")
    args = {
        "model": ["model", "show", f],
        "sweep": ["sweep", f, "--out", tmp_path / "o"],
        "gains": ["control", "--gains", f, "--duration", "0.01", "--out", tmp_path / "o"],
        "plant": ["control", "--plant", f, "--duration", "0.01", "--out", tmp_path / "o"],
    }[kind]
    if kind == "sweep":
        pytest.importorskip("distributed")
    code, _, err = cli(capsys, *args)
    one_line_error(code, err, f"{f}: nested about 3000 levels deep")
    assert "RecursionError" not in err


@pytest.mark.parametrize("arg", [3, 2.5, {"name": "lomp"}, None, b"lomp", ["lomp"]])
def test_load_model_names_a_wrong_argument(arg):
    with pytest.raises(InputError, match=r"argument 'name_or_path'.*got " + type(arg).__name__):
        pkmdyn.load_model(arg)


@pytest.mark.parametrize(
    "exc, status, needle",
    [
        (
            ValueError("a bug"),
            1,
            "internal error: ValueError: a bug (a bug in pkmdyn: please report",
        ),
        (InputError("bad input"), 2, "error: bad input"),
        (ModelError("bad model"), 2, "error: bad model"),
    ],
)
def test_main_separates_user_errors_from_bugs(exc, status, needle, monkeypatch, capsys, tmp_path):
    from pkmdyn import cli as cli_mod

    def boom(model):
        raise exc

    monkeypatch.setattr(cli_mod, "_load", boom)
    code, _, err = cli(capsys, "kinematics", "--out", tmp_path / "o")
    one_line_error(code, err, needle, status=status)
    assert issubclass(InputError, ValueError) and issubclass(InputError, PkmdynError)


@pytest.mark.parametrize(
    "args",
    [
        ["dynamics", "--dt", "0.02", "--wrench", "0", "0", "0", "0", "0", "0"],
        ["kinematics", "--dt", "0.02"],
        ["control", "--duration", "0.02", "--kp", "0", "0", "0", "--kv", "0", "0", "0"],
        ["design", "--dt", "0.02"],
    ],
)
def test_no_numpy_warning_reaches_stderr(args, tmp_path, capsys, recwarn):
    code, _, err = cli(capsys, *args, "--out", tmp_path / "o")
    assert code == 0, err
    assert "Warning" not in err
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


@pytest.mark.parametrize(
    "rows, needle",
    [
        ("extra", "the first 501 match, then the file has 1 extra and 0 missing rows"),
        ("missing", "the first 500 match, then the file has 0 extra and 1 missing rows"),
        ("shifted", "sample 491 has t = "),
    ],
)
def test_measured_forces_mismatch_names_the_right_sample(rows, needle, tmp_path):
    from pkmdyn.io.files import read_measured_forces

    t = np.arange(501) * 1e-3
    tm = {"extra": np.r_[t, 0.501], "missing": t[:-1], "shifted": t + (np.arange(501) >= 491)}
    f = tmp_path / "m.csv"
    np.savetxt(f, np.column_stack([tm[rows], np.zeros((tm[rows].size, 3))]), delimiter=",",
               header="t,tau1,tau2,tau3", comments="", fmt="%.9f")  # fmt: skip
    with pytest.raises(InputError, match="must hold the trajectory's 501 sample times") as ex:
        read_measured_forces(f, t, 3)
    assert needle in str(ex.value) and "sample 0" not in str(ex.value)


# ------------------------------------------------------------------ 7. lengths and records


@pytest.mark.parametrize("extra", [1, -1, 300])
@pytest.mark.parametrize("api", ["inverse_dynamics", "forward_dynamics", "joint_space"])
def test_wrench_rows_must_equal_samples(api, extra, model, circle):
    n = 40
    q, qd, qdd = circle.q[:n], circle.qd[:n], circle.qdd[:n]
    we = np.zeros((n + extra, 6))
    call = {
        "inverse_dynamics": lambda: pkmdyn.inverse_dynamics(model, q, qd, qdd, wrench_ext=we),
        "forward_dynamics": lambda: pkmdyn.forward_dynamics(
            model, q, qd, np.zeros(3), wrench_ext=we
        ),
        "joint_space": lambda: pkmdyn.joint_space(model, q, qd, wrench_ext=we),
    }[api]
    with pytest.raises(InputError, match=rf"wrench_ext has {n + extra} rows but there are {n} "):
        call()


def test_forward_dynamics_tau_rows_must_equal_samples(model, circle):
    q, qd = circle.q[:10], circle.qd[:10]
    with pytest.raises(InputError, match="tau has 11 rows but q has 10 samples"):
        pkmdyn.forward_dynamics(model, q, qd, np.zeros((11, 3)))


@pytest.mark.parametrize("duration", [0.05, 0.1])
def test_control_records_the_duration_that_ran(duration, tmp_path, capsys):
    out = tmp_path / "c"
    code, _, err = cli(capsys, "control", "--duration", duration, "--compensation", "none",
                       "--out", out)  # fmt: skip
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    run = json.loads((out / "manifest.json").read_text())["run"]
    assert summary["trajectory"]["duration_s"] == pytest.approx(duration, abs=1e-12)
    assert run["trajectory"]["duration_s"] == pytest.approx(duration, abs=1e-12)
    assert run["options"]["duration"] == duration
    assert run["trajectory"]["samples"] == round(duration / 1e-3) + 1


def test_locked_folder_is_the_same_lock(tmp_path):
    with locked_folder(tmp_path / "x"):
        with pytest.raises(OutputError, match="in use"):
            with output_folder(tmp_path / "x"):
                pass


def test_fast_csv_reader_equals_the_careful_one(tmp_path, monkeypatch):
    """pyarrow's reader (plain files) and the csv-module reader give the same numbers, bit for
    bit; a file the fast one cannot take (a comment line) still reads."""
    import pkmdyn.io.files as files

    rng = np.random.default_rng(1)
    vals = np.column_stack([np.arange(500) * 1e-3, rng.normal(size=(500, 3))])
    p = tmp_path / "t.csv"
    p.write_text("t,a,b,c\n" + "\n".join(",".join(repr(float(x)) for x in r) for r in vals))
    fast = files.read_columns(p, "trajectory", min_rows=2)
    monkeypatch.setattr(files, "_read_fast", lambda text, min_rows: None)
    slow = files.read_columns(p, "trajectory", min_rows=2)
    assert all(np.array_equal(fast[k], slow[k]) for k in slow)
    assert np.array_equal(fast["a"], vals[:, 1])
