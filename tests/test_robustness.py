"""Never a silent wrong answer, never a half-written folder (issue 11).

Transactional outputs, one-line errors for OS errors and user mistakes, numbers checked at the
edge, honest derivatives of measured paths, a simulated plant kept inside its workspace, and a
memory estimate before a large run. Most commands run in-process through ``pkmdyn.cli.main``
(fast); the interrupt test runs a subprocess and sends SIGINT.
"""

import errno
import io
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

# ------------------------------------------------------------------ helpers
from conftest import cli
from pkmdyn import InputError, LimitError, inverse_dynamics, joint_space, mechanism_for
from pkmdyn.io import read_trajectory
from pkmdyn.io.outputs import OutputError, dumps_json, output_folder


def assert_one_line_error(code, err, *needles):
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in err, err


def circle_csv(path, model, *, dt=1e-3, resolution=None):
    """The paper circle's platform centre x,y,z [m] at step dt, optionally rounded."""
    mech = mechanism_for(model)
    ex = mech.path("paper_circle", dt=dt)
    p = mech.inverse(ex.q, ex.qd, ex.qdd).p
    if resolution is not None:
        p = np.round(p / resolution) * resolution
    np.savetxt(
        path, np.column_stack([ex.t, p]), delimiter=",", header="t,x,y,z", comments="", fmt="%.9f"
    )
    return ex


# ------------------------------------------------------------------ 1. transactional outputs


def test_output_folder_replaces_atomically_and_keeps_user_files(tmp_path):
    target = tmp_path / "run"
    with output_folder(target, info={"command": "test"}) as o:
        (o.path / "a.csv").write_text("t,x\n0,1\n1,2\n")
        (o.path / "old_only.txt").write_text("x")
        assert not target.exists()  # nothing visible before the commit
    man = json.loads((target / "manifest.json").read_text())
    assert {f["file"]: f.get("rows") for f in man["files"]} == {"a.csv": 2, "old_only.txt": None}
    assert man["run"] == {"command": "test"}
    (target / "notes.txt").write_text("the user's own file")
    with output_folder(target) as o:
        (o.path / "a.csv").write_text("t,x\n0,1\n")
    assert sorted(p.name for p in target.iterdir()) == ["a.csv", "manifest.json", "notes.txt"]
    assert [f["rows"] for f in json.loads((target / "manifest.json").read_text())["files"]] == [1]
    assert not list(tmp_path.glob(".run.*"))  # no lock, temp or old folder left


def test_failed_run_leaves_previous_contents(tmp_path):
    target = tmp_path / "run"
    with output_folder(target) as o:
        (o.path / "dynamics.csv").write_text("t\n0\n")
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    with pytest.raises(RuntimeError):
        with output_folder(target) as o:
            (o.path / "dynamics.csv").write_text("t\n0\n1\n")  # half a run
            raise RuntimeError("solver failed")
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    # disk full while writing: the previous run survives, one clear error
    with pytest.raises(OutputError, match="disk full"):
        with output_folder(target) as o:
            raise OSError(errno.ENOSPC, "No space left on device", str(o.path / "x.csv"))
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert not list(tmp_path.glob(".run.*"))


#: a helper process: hold the lock of the folder argv[1] until killed
HOLD_LOCK = """
import sys, time
from pkmdyn.io.outputs import locked_folder
with locked_folder(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(120)
"""


def test_second_run_into_a_folder_in_use_is_refused(tmp_path, capsys):
    target = tmp_path / "run"
    with output_folder(target):
        with pytest.raises(OutputError, match=r"in use by another pkmdyn run \(pid"):
            with output_folder(target):
                pass
    # a lock held by another live process refuses the CLI too
    holder = subprocess.Popen(
        [sys.executable, "-c", HOLD_LOCK, str(target)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert holder.stdout.readline().strip() == "locked"
        code, _, err = cli(capsys, "kinematics", "--out", target, "--dt", "0.01")
        assert_one_line_error(code, err, "in use by another pkmdyn run", f"pid {holder.pid}")
    finally:
        holder.kill()
        holder.wait()
    # a stale lock (of a process that is gone, here killed) is taken over, with a note
    code, out, err = cli(capsys, "kinematics", "--out", target, "--dt", "0.02")
    assert code == 0, err
    assert err.strip().startswith(
        f"note: recovered the stale lock of a pkmdyn run that is gone (pid {holder.pid}"
    ), err
    names = {f["file"] for f in json.loads((target / "manifest.json").read_text())["files"]}
    assert names == {
        "kinematics.csv",
        "kinematics.columns.csv",
        "kinematics.schema.json",
        "kinematics.png",
        "kinematics.svg",
    }


def test_ctrl_c_during_paper_leaves_previous_contents(tmp_path):
    target = tmp_path / "study"
    target.mkdir()
    (target / "previous.txt").write_text("an earlier run")
    p = subprocess.Popen(
        [sys.executable, "-m", "pkmdyn.cli", "paper", "--out", str(target)]
        + ["--dt", "0.004", "--control-duration", "0.3"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while not list(tmp_path.glob(".study.pkmdyn-tmp-*")) and time.time() < deadline:
        time.sleep(0.05)  # wait until the run writes (imports take ~1-2 s)
    time.sleep(0.5)
    assert p.poll() is None, p.communicate()
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert err.strip().splitlines() == [f"error: interrupted: nothing written to {target}"]
    assert sorted(x.name for x in target.iterdir()) == ["previous.txt"]
    assert (target / "previous.txt").read_text() == "an earlier run"
    assert not list(tmp_path.glob(".study.*"))


def test_interrupt_swallowed_by_a_finaliser_still_discards_the_run(tmp_path, capsys):
    """Python only prints an exception raised in a finaliser or weakref callback: a Ctrl-C
    landing there (once, matplotlib's) let the run finish and commit. Counted by the CLI's
    handler, it makes the commit discard the run, and no traceback is printed."""
    import pkmdyn.io.outputs as O

    class Finalised:
        def __del__(self):  # the handler runs here, as if the signal had arrived here
            O._on_interrupt(signal.SIGINT, None)

    old_int, old_term = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    old_hook = sys.unraisablehook
    target = tmp_path / "run"
    target.mkdir()
    (target / "previous.txt").write_text("an earlier run")
    try:
        O.catch_interrupts()
        with pytest.raises(O.Interrupted, match="nothing written"):
            with O.output_folder(target) as out:
                (out.path / "a.txt").write_text("new")
                Finalised()  # collected at once: the KeyboardInterrupt is swallowed
                (out.path / "b.txt").write_text("the run went on")
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        sys.unraisablehook = old_hook
    assert sorted(x.name for x in target.iterdir()) == ["previous.txt"]
    assert not list(tmp_path.glob(".run.*"))
    assert "Exception ignored" not in capsys.readouterr().err


def test_swallowed_interrupt_stops_the_run_at_its_next_progress_step(tmp_path, capsys):
    """The swallowed Ctrl-C also stops the run early: at the end of the step it landed in
    (StepLog) or at the next progress update, not after the remaining work; and only once (a
    later run in the same process is not stopped by it)."""
    import pkmdyn.io.outputs as O
    from pkmdyn.studies.common import ProgressLines, StepLog, progress_bar

    class Finalised:
        def __del__(self):
            O._on_interrupt(signal.SIGINT, None)

    old_int, old_term = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    old_hook = sys.unraisablehook
    done = []
    try:
        O.catch_interrupts()
        log = StepLog()
        with pytest.raises(KeyboardInterrupt):
            for step in ("figures", "tables"):
                with log.step(step):
                    Finalised()  # swallowed inside the step
                    done.append(step)
        assert done == ["figures"]
        with log.step("a later run"):  # counted once: it does not stop again
            pass
        for update in (progress_bar(None, 10, "work")[0], ProgressLines("work", io.StringIO())):
            Finalised()
            with pytest.raises(KeyboardInterrupt):
                update(1, 10)
            update(2, 10)
    finally:
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
        sys.unraisablehook = old_hook
    assert "Exception ignored" not in capsys.readouterr().err


# ------------------------------------------------------------------ 2. bad paths: one line


COMMANDS = {
    "kinematics": ["kinematics", "--dt", "0.05"],
    "dynamics": ["dynamics", "--dt", "0.05"],
    "control": ["control", "--duration", "0.01"],
    "paper": ["paper", "--dt", "0.05", "--control-duration", "0.01"],
}


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_bad_out_paths_are_one_line_errors(command, tmp_path, capsys):
    a_file = tmp_path / "results.txt"
    a_file.write_text("not a folder")
    code, _, err = cli(capsys, *COMMANDS[command], "--out", a_file)
    assert_one_line_error(code, err, "exists and is not a folder")
    assert a_file.read_text() == "not a folder"
    # a folder below a regular file: "not a directory" (a read-only parent cannot be made
    # to fail under root, which these tests run as; ENOTDIR is the same code path)
    code, _, err = cli(capsys, *COMMANDS[command], "--out", a_file / "sub")
    assert_one_line_error(code, err, "not a directory")
    code, _, err = cli(capsys, *COMMANDS[command], "--out", tmp_path / ("n" * 300))
    assert_one_line_error(code, err, "name too long")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.txt"]


def test_export_mjcf_bad_paths_and_atomic_file(tmp_path, capsys):
    code, _, err = cli(capsys, "export", "mjcf", "lomp", "-o", tmp_path)
    assert_one_line_error(code, err, "not a regular file")
    (tmp_path / "f").write_text("x")
    code, _, err = cli(capsys, "export", "mjcf", "lomp", "-o", tmp_path / "f" / "m.xml")
    assert_one_line_error(code, err, "not a directory")
    code, _, err = cli(capsys, "export", "mjcf", "lomp", "-o", tmp_path / "m.xml")
    assert code == 0 and (tmp_path / "m.xml").read_text().rstrip().endswith("</mujoco>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f", "m.xml"]


def test_usage_errors_are_one_line(capsys, tmp_path):
    code, _, err = cli(capsys, "dynamics", "--out", tmp_path / "o", "--bogus")
    assert_one_line_error(code, err, "No such option", "--help")


# ------------------------------------------------------------------ 3. numbers at the edge


@pytest.mark.parametrize(
    "args, needle",
    [
        (["dynamics", "--wrench", "0", "0", "1e300", "0", "0", "0"], "--wrench: fz = 1e+300"),
        (["dynamics", "--wrench", "0", "0", "inf", "0", "0", "0"], "must be finite"),
        (["dynamics", "--dt", "0"], "--dt must be finite and > 0"),
        (["dynamics", "--dt", "nan"], "--dt must be finite"),
        (["kinematics", "--dt", "5"], "longer than the trajectory (1 s)"),
        (["control", "--duration", "0"], "--duration must be finite and > 0"),
        (["control", "--duration", "-1"], "--duration must be finite and > 0"),
        (["control", "--noise", "-1e-6"], "--noise must be finite and >= 0"),
        (["control", "--quantisation", "inf"], "--quantisation must be finite"),
        (["control", "--kp", "1", "2", "inf", "--kv", "1", "2", "3"], "kp[2] = inf"),
        (["control", "--kp", "1", "2", "3", "--kv", "1", "-2", "3"], "kv[1] = -2"),
        (["paper", "--control-duration", "0"], "--control-duration must be finite and > 0"),
        (["kinematics", "--smooth", "20"], "--smooth applies to a --trajectory file"),
    ],
)
def test_numbers_are_checked_at_the_edge(args, needle, tmp_path, capsys):
    code, _, err = cli(capsys, *args, "--out", tmp_path / "o")
    assert_one_line_error(code, err, needle)
    assert not (tmp_path / "o").exists()


def test_load_csv_and_gains_file_ranges(tmp_path, capsys):
    load = tmp_path / "load.csv"
    load.write_text("t,fx,fy,fz,mx,my,mz\n0,0,0,100,0,0,0\n0.5,0,0,2e9,0,0,0\n1,0,0,1,0,0,0\n")
    code, _, err = cli(capsys, "dynamics", "--dt", "0.05", "--load", load, "--out", tmp_path / "o")
    assert_one_line_error(code, err, "load.csv: fz, sample 1 (t = 0.5 s) = 2e+09")
    gains = tmp_path / "g.toml"
    gains.write_text("kp = [1.0, inf, 3.0]\nkv = [1.0, 2.0, 3.0]\n")
    code, _, err = cli(capsys, "control", "--gains", gains, "--out", tmp_path / "o")
    assert_one_line_error(code, err, "g.toml: field 'kp.1'")


def test_non_finite_model_field_is_refused(tmp_path, capsys):
    import re
    from importlib.resources import files

    text = (files("pkmdyn.model") / "presets" / "lomp.toml").read_text()
    bad_text, n = re.subn(r"(mass = )25\.8", r"\1inf", text, count=1)
    assert n == 1
    bad = tmp_path / "bad.toml"
    bad.write_text(bad_text)
    code, _, err = cli(capsys, "dynamics", "--model", bad, "--dt", "0.05", "--out", tmp_path / "o")
    assert_one_line_error(code, err, "bad.toml", "mass")
    assert "not valid TOML" not in err
    assert not (tmp_path / "o").exists()


def test_json_never_contains_nan_or_infinity():
    assert dumps_json({"a": [1.0, 2.0]}) == json.dumps({"a": [1.0, 2.0]}, indent=2)
    with pytest.raises(OutputError, match=r"summary\.json: dynamics\.tau_N\[1\] = inf"):
        dumps_json({"dynamics": {"tau_N": [1.0, float("inf")]}}, "summary.json")


# ------------------------------------------------------------------ 4. measured trajectories


def test_rounded_circle_refused_then_smoothed(model, tmp_path, capsys):
    """1 kHz, 1 µm rounding: the quintic spline alone gives ~52 % wrong actuator forces."""
    path = tmp_path / "measured.csv"
    exact = circle_csv(path, model, resolution=1e-6)
    with pytest.raises(InputError, match=r"position noise or rounding of 2\.9.e-07 m.*--smooth"):
        read_trajectory(path, model)
    we = model.wrench_ext
    ref = inverse_dynamics(model, exact.q, exact.qd, exact.qdd, wrench_ext=we, t=exact.t)
    raw = read_trajectory(path, model, check=False)  # what earlier versions silently did
    bad = inverse_dynamics(model, raw.q, raw.qd, raw.qdd, wrench_ext=we, t=raw.t)
    peak = np.abs(ref.tau).max()
    assert np.abs(bad.tau - ref.tau).max() / peak > 0.3
    tr = read_trajectory(path, model, smooth_hz=20)
    res = inverse_dynamics(model, tr.q, tr.qd, tr.qdd, wrench_ext=we, t=tr.t)
    err = np.abs(res.tau - ref.tau).max() / peak
    assert err < 0.02, err  # measured 0.55 % (26 N of 4780 N, at a velocity reversal)
    d = tr.params["derivatives"]
    assert d["smooth_hz"] == 20 and d["window_samples"] == 85
    # the CLI refuses with the advice, and records the cutoff in the outputs with --smooth
    code, _, err_txt = cli(capsys, "kinematics", "--trajectory", path, "--out", tmp_path / "k")
    assert_one_line_error(code, err_txt, "give --smooth HZ")
    code, out, err_txt = cli(
        capsys, "kinematics", "--trajectory", path, "--smooth", "20", "--out", tmp_path / "k"
    )
    assert code == 0, err_txt
    man = json.loads((tmp_path / "k" / "manifest.json").read_text())
    assert man["run"]["trajectory"]["derivatives"]["smooth_hz"] == 20.0


def test_exact_csv_passes_and_undersampled_path_flagged(model, tmp_path):
    path = tmp_path / "fine.csv"
    circle_csv(path, model, dt=1e-3)  # 9 decimals: 1 nm, passes at 1 kHz
    tr = read_trajectory(path, model)
    assert tr.params["derivatives"]["method"].startswith("interpolating spline")
    t = np.linspace(0, 1, 41)  # a 3 Hz circle sampled at 40 Hz: 6.7 samples per reversal
    w = 2 * np.pi * 3
    rows = np.column_stack([t, 0.1 * np.cos(w * t), 0.1 * np.sin(w * t), np.full_like(t, 1.2)])
    p = tmp_path / "coarse.csv"
    np.savetxt(p, rows, delimiter=",", header="t,x,y,z", comments="", fmt="%.12g")
    with pytest.raises(InputError, match=r"coarse\.csv: column '.': under-sampled.*samples apart"):
        read_trajectory(p, model)


# ------------------------------------------------------------------ 5. simulation, rest, empty


def test_robot_at_rest_gives_static_forces(model, tmp_path, capsys):
    q = np.array([0.05, -0.03, 1.3])
    t = np.arange(50) * 0.01
    rows = np.column_stack([t, np.tile(q, (t.size, 1))])
    p = tmp_path / "rest.csv"
    np.savetxt(p, rows, delimiter=",", header="t,alpha,beta,l4", comments="", fmt="%.12g")
    code, out, err = cli(capsys, "dynamics", "--trajectory", p, "--out", tmp_path / "o", "--json")
    assert code == 0, err
    summary = json.loads(out)
    assert summary["friction_energy_J"] == 0.0
    data = np.loadtxt(tmp_path / "o" / "dynamics.csv", delimiter=",", skiprows=1)
    cols = (tmp_path / "o" / "dynamics.csv").read_text().splitlines()[0].split(",")
    tau = data[:, [cols.index(f"tau{i}") for i in (1, 2, 3)]]
    # independent check: static equilibrium in joint space, J^T tau = g(q) - Q_ext
    js = joint_space(model, q[None], np.zeros((1, 3)), wrench_ext=model.wrench_ext)
    rhs = js.g[0] - js.Q_ext[0]
    np.testing.assert_allclose(js.J[0].T @ tau[0], rhs, rtol=1e-6, atol=1e-6 * np.abs(rhs).max())
    np.testing.assert_allclose(tau, np.tile(tau[0], (t.size, 1)), atol=1e-9)


def test_plant_leaving_its_workspace_stops_the_simulation(model):
    from pkmdyn.sim import Gains, make_controller, simulate, true_friction_plant

    traj = mechanism_for(model).path("paper_circle", dt=1e-3).until(0.4)
    weak = Gains(kp=(10.0, 10.0, 10.0), kv=(1.0, 1.0, 1.0))
    ctrl = [make_controller("pd", model, traj, gains=weak)]
    push = np.r_[0.0, 0.0, -2e5, 0.0, 0.0, 0.0]  # 200 kN down on the platform, no feedforward
    plant = true_friction_plant(model)
    with pytest.raises(LimitError, match=r"simulation stopped at t = 0\.\d+ s.*'pd'.*stroke"):
        simulate(plant, ctrl, traj, wrench_ext=push, method="euler", dt_plant=1e-3)


def test_empty_and_zero_length_trajectories(model):
    from pkmdyn.sim import Gains, make_controller, simulate, true_friction_plant

    traj = mechanism_for(model).path("paper_circle", dt=1e-3)
    with pytest.raises(InputError, match="duration must be finite and > 0"):
        traj.until(0.0)
    with pytest.raises(InputError, match="shorter than one sampling step"):
        traj.until(1e-4)
    one = type(traj)(traj.t[:1], traj.q[:1], traj.qd[:1], traj.qdd[:1], "one")
    g = Gains(kp=(1.0, 1.0, 1.0), kv=(1.0, 1.0, 1.0))
    ctrl = [make_controller("pd", model, one, gains=g)]
    with pytest.raises(InputError, match="needs at least 2 samples"):
        simulate(true_friction_plant(model), ctrl, one)
    from pkmdyn.studies import run_dynamics

    empty = type(traj)(traj.t[:0], traj.q[:0], traj.qd[:0], traj.qdd[:0], "empty")
    with pytest.raises(InputError, match="empty: dynamics needs at least 1 sample"):
        run_dynamics(model, empty, model.wrench_ext, "/nonexistent/never-written")


# ------------------------------------------------------------------ 6. memory


def test_over_large_request_is_refused_with_the_estimate(tmp_path, capsys):
    # streamed, memory stays bounded at any length (docs: LazyTrajectory), but 1e12 samples'
    # tables fit on no disk: refused before anything is written, naming the size and the fix
    code, _, err = cli(capsys, "dynamics", "--dt", "1e-12", "--out", tmp_path / "o")
    assert_one_line_error(code, err, "GB of tables", "--dt")
    # unstreamed, 1e7 samples need ~90 GB: refused, and the message names the streaming option
    code, _, err = cli(capsys, "dynamics", "--dt", "1e-7", "--no-stream", "--out", tmp_path / "p")
    assert_one_line_error(code, err, "samples needs about", "--stream")
    assert not (tmp_path / "o").exists()


def test_dynamics_progress_on_a_terminal_only(model, tmp_path, monkeypatch):
    """Blocks with a progress bar give the same numbers; no bar when not a terminal."""
    import io

    from rich.console import Console

    from pkmdyn.studies import common

    traj = mechanism_for(model).path("paper_circle", dt=1 / 300)
    plain = common.run_dynamics(model, traj, model.wrench_ext, tmp_path / "a")
    monkeypatch.setattr(common, "BLOCK", 100)
    buf = io.StringIO()
    tty = Console(file=buf, force_terminal=True, width=80)
    blocked = common.run_dynamics(model, traj, model.wrench_ext, tmp_path / "b", console=tty)
    np.testing.assert_allclose(blocked["results"][1].tau, plain["results"][1].tau, atol=1e-9)
    assert "inverse dynamics" in buf.getvalue()
    buf = io.StringIO()
    log = Console(file=buf, force_terminal=False)
    common.run_dynamics(model, traj, model.wrench_ext, tmp_path / "c", console=log)
    assert buf.getvalue() == ""
