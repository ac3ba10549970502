"""Studies behind the CLI commands, for any mechanism: kinematics, dynamics, control.

Each ``run_*`` function computes with the public API, writes its files into a folder and returns
a JSON-ready summary (units in the keys).
"""

from __future__ import annotations

import dataclasses
from contextlib import nullcontext
from pathlib import Path

import numpy as np

from ..dynamics import inverse_dynamics
from ..errors import InputError
from ..io import write_table
from ..io.outputs import atomic_write_text, dumps_json, raise_if_interrupted
from ..mechanisms import mechanism_for
from ..report import plot_control, plot_drive_forces, plot_kinematics
from ..sim import Gains, make_controller, simulate, true_friction_plant
from ..trajectory import LazyTrajectory, zero_crossings

__all__ = [
    "COMPENSATIONS",
    "DYNAMICS_BYTES_PER_SAMPLE",
    "FIGURES",
    "MAX_LINES",
    "ProgressLines",
    "StepLog",
    "control_cases",
    "dynamics_checks",
    "dynamics_memory",
    "dynamics_summary",
    "dynamics_text",
    "identify_from_plant",
    "plot_tracking",
    "progress_bar",
    "progress_reporter",
    "run_control",
    "run_dynamics",
    "run_kinematics",
    "stream_dynamics",
]


#: peak memory of ``run_dynamics`` per trajectory sample [bytes], measured on the lomp preset
#: (12 joints) with friction: both results, the kinematics, the CSV table and the figure
#: (8.06 kB traced by tracemalloc, 8.9 kB of resident memory at 50 001 samples)
DYNAMICS_BYTES_PER_SAMPLE = 9_000
#: reference joint count of that measurement
_REF_JOINTS = 12
#: samples per block of the inverse dynamics when a progress bar is shown
BLOCK = 16_384
#: file stems of the figures of :func:`run_dynamics` and :func:`run_control`, named by what
#: they show (the paper study passes the paper's figure numbers instead)
FIGURES = {
    "drive_forces": "actuator_forces",
    "tracking": "tracking",
    "tracking_errors": "tracking_errors",
}


def _figures(figures) -> dict:
    unknown = set(figures or {}) - set(FIGURES)
    if unknown:
        raise InputError(f"figures: unknown {sorted(unknown)} (known: {', '.join(FIGURES)})")
    return {**FIGURES, **(figures or {})}


def dynamics_memory(model, n: int, *, stream: bool = False, lazy: bool = False) -> float:
    """Estimated peak memory [bytes] of :func:`run_dynamics` on ``n`` samples: about
    DYNAMICS_BYTES_PER_SAMPLE x n, scaled by the joint count (the arrays are (n, nj, 6)); with
    ``stream`` (:func:`stream_dynamics`) one block plus the trajectory's arrays (t, q, qd, qdd:
    8 (1 + 3 nq) bytes per sample, twice while it is made), which a ``lazy`` path does not
    keep."""
    nj = max(int(model.topology.nj), 1)
    if stream:
        nq = 6
        block = DYNAMICS_BYTES_PER_SAMPLE * STREAM_BLOCK * nj / _REF_JOINTS
        return float(block if lazy else 8 * (1 + 3 * nq) * n * 2 + block)
    return float(DYNAMICS_BYTES_PER_SAMPLE * n * nj / _REF_JOINTS)


def _need_samples(traj, what: str, n: int = 1) -> None:
    if traj.size < n:
        raise InputError(
            f"{traj.name or 'trajectory'}: {what} needs at least {n} sample(s), got {traj.size}"
        )


def write_summary(path, summary: dict) -> None:
    """``summary.json`` without NaN or Infinity (OutputError naming the key otherwise)."""
    atomic_write_text(path, dumps_json(summary, Path(path).name) + "\n")


def run_kinematics(model, traj, out, *, table_format: str = "csv") -> dict:
    """Write kinematics.csv (or .parquet), its column guides and kinematics.png; return the
    files and the actuator-velocity reversals."""
    _need_samples(traj, "kinematics")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mech = mechanism_for(model)
    kin = mech.inverse(traj.q, traj.qd, traj.qdd)
    csv_path = out / ("kinematics.csv" if table_format == "csv" else "kinematics.parquet")
    write_table(out / "kinematics.csv", mech.kinematics_table(traj.t, kin), format=table_format)
    png = plot_kinematics(traj.t, kin, out / "kinematics.png")
    rev = [zero_crossings(traj.t, kin.ld[:, i]).tolist() for i in range(kin.ld.shape[1])]
    return {"csv": str(csv_path), "png": str(png), "reversals": rev, "kinematics": kin}


def dynamics_summary(t, first, final) -> dict:
    """Peak actuator forces, iterations, largest joint reactions and friction energy (SI keys).

    ``first`` is the frictionless solution, ``final`` the friction-converged one.
    """
    f0 = np.linalg.norm(first.wrench[:, :, :3], axis=2).max(axis=0)
    f1 = np.linalg.norm(final.wrench[:, :, :3], axis=2).max(axis=0)
    peaks = []
    for i in range(final.tau.shape[1]):
        k = int(np.argmax(np.abs(final.tau[:, i])))
        peaks.append(
            {"actuator": final.actuators[i], "tau_N": float(final.tau[k, i]), "t_s": float(t[k])}
        )
    peaks0 = []
    for i in range(first.tau.shape[1]):
        k = int(np.argmax(np.abs(first.tau[:, i])))
        peaks0.append(
            {"actuator": first.actuators[i], "tau_N": float(first.tau[k, i]), "t_s": float(t[k])}
        )
    act = [final.joints.index(a) for a in final.actuators]
    return {
        "iterations": int(final.iterations.max()),
        "iterations_engineering_1N": int(final.iterations_engineering.max()),
        "max_drive_force_N": {
            "frictionless": float(np.abs(first.tau).max()),
            "friction": float(np.abs(final.tau).max()),
        },
        "drive_force_peaks": peaks,
        "drive_force_peaks_frictionless": peaks0,
        "max_joint_force_N": {
            j: {"frictionless": float(a), "friction": float(b)}
            for j, a, b in zip(final.joints, f0, f1, strict=True)
        },
        "max_actuator_friction_N": float(np.linalg.norm(final.friction[:, act, :3], axis=2).max()),
        "friction_energy_J": float(-np.trapezoid(final.friction_power.sum(axis=1), t)),
    }


def dynamics_checks(model, traj, result, frictionless=None, kin=None) -> list[dict]:
    """The checks of a dynamics run, in plain words: whether friction more than doubles the
    peak actuator effort (coefficients far too large), and each actuator's motor demand
    through the screw (peak and RMS torque [N·m], peak speed [rev/min]) against the ratings
    the model file gives (``[joints.motor]``; not checked without them).

    Returns
    -------
    list of dict
        ``{"check", "ok", "message"}`` per rating checked (JSON-ready).
    """
    out = []
    if frictionless is not None and result is not frictionless:
        # friction that more than doubles the peak actuator effort is a sign of coefficients
        # off by orders of magnitude (say mu_c = 5): the fixed point is reported, not hidden
        peak0 = float(np.abs(frictionless.tau).max())
        peak1 = float(np.abs(result.tau).max())
        ratio = peak1 / peak0 if peak0 > 0 else np.inf
        out.append(
            {
                "check": "friction share",
                "ok": bool(ratio <= 2.0),
                "message": f"friction raises the peak actuator effort {ratio:.3g}x (from "
                f"{peak0:.4g} to {peak1:.4g}; more than 2x suggests friction coefficients "
                "far too large: check mu_c, mu_v and the radii)",
            }
        )
    if not any(j.motor is not None for j in model.actuated_joints):
        return out
    from .design import drive_sizing

    sizing = drive_sizing(model, traj, result, frictionless, kin=kin)
    words = {"torque_peak": "peak torque", "torque_rms": "RMS torque", "speed_peak": "peak speed"}
    for name, a in sizing["actuators"].items():
        for key, m in a["margins"].items():
            unit = m["unit"].replace("N*m", "N·m")
            rel = "over" if not m["ok"] else "within"
            out.append(
                {
                    "check": f"{name} motor {key}",
                    "ok": bool(m["ok"]),
                    "message": f"{name} motor {words[key]} {m['demand']:.4g} {unit} is {rel} its "
                    f"rating {m['rating']:.4g} {unit} ({100 * m['utilisation']:.0f} %)",
                }
            )
    return out


#: the human summary of a run stays under this many lines (actuators beyond are summed up)
MAX_LINES = 30


def dynamics_text(summary: dict, *, model: str, folder=None) -> list[str]:
    """The human summary of ``pkmdyn dynamics`` (at most :data:`MAX_LINES` lines): failed
    checks first, in plain words, then the peak actuator forces [N] with their times [s],
    iterations, the largest joint force [N], the friction energy [J], the velocity reversals
    [s] and the files written. Takes the summary of :func:`run_dynamics` or
    :func:`stream_dynamics`."""
    lines = [f"FAILED: {c['message']}" for c in summary.get("checks", []) if not c["ok"]]
    streamed = summary.get("streamed", False)
    fr = summary.get("friction", True)
    tr = summary.get("trajectory", {})
    span = f" over {tr['duration_s']:g} s" if "duration_s" in tr else ""
    lines.append(
        f"{model} along {tr.get('name') or 'the trajectory'}: {summary['samples']} samples{span}, "
        f"friction {'on' if fr else 'off'}" + (" (streamed)" if streamed else "")
    )
    if streamed:
        case = summary["friction" if fr else "frictionless"]
        peaks, iters = case["drive_force_peaks"], case.get("iterations")
        other = {p["actuator"]: p for p in summary["frictionless"]["drive_force_peaks"]}
        energy = case.get("friction_energy_J")
    else:
        peaks, iters = summary["drive_force_peaks"], summary["iterations"]
        other = {p["actuator"]: p for p in summary.get("drive_force_peaks_frictionless", [])}
        energy = summary.get("friction_energy_J")
    both = fr and other
    lines.append(
        "peak actuator forces (largest |tau|"
        + (", with friction; without friction):" if both else "):")
    )
    shown = peaks if len(peaks) <= 12 else sorted(peaks, key=lambda p: -abs(p["tau_N"]))[:12]
    for p in shown:
        text = f"  {p['actuator']:>4}  {p['tau_N']:+10.1f} N at t = {p['t_s']:.3f} s"
        if both and p["actuator"] in other:
            text += f"; {other[p['actuator']]['tau_N']:+.1f} N"
        lines.append(text)
    if len(shown) < len(peaks):
        lines.append(f"  ... and {len(peaks) - len(shown)} more actuators (summary.json)")
    if iters is not None and fr:
        eng = summary.get("iterations_engineering_1N")
        lines.append(
            f"friction iterations: at most {iters} per sample"
            + (f" ({eng} to the 1 N tolerance)" if eng is not None else "")
        )
    joints = summary.get("max_joint_force_N")
    if joints:
        j = max(joints, key=lambda k: joints[k]["friction"])
        lines.append(
            f"largest joint force: {joints[j]['friction']:.1f} N at {j}"
            + (f" ({joints[j]['frictionless']:.1f} N without friction)" if fr else "")
        )
    if energy is not None and fr:
        extra = summary.get("max_actuator_friction_N")
        lines.append(
            f"friction: {energy:.3g} J dissipated"
            + (f", at most {extra:.3g} N in an actuated joint" if extra is not None else "")
        )
    rev = summary.get("reversal_times_s")
    if rev is not None:
        names = [p["actuator"] for p in peaks]
        parts = [
            f"{a} " + (", ".join(f"{x:.3f}" for x in r) if r else "none")
            for a, r in zip(names, rev, strict=False)
        ]
        lines.append("actuator velocity reversals [s]: " + "; ".join(parts))
    checks = summary.get("checks")
    if checks is not None:
        motors = [c for c in checks if c["check"] != "friction share"]
        if all(c["ok"] for c in checks):
            what = f"{len(motors)} motor ratings" if motors else "no motor ratings in the model"
            lines.append(f"checks: friction share and {what}, all passed")
    if folder is not None:
        lines.append(f"wrote {folder}/ (dynamics.csv, figures, summary.json, manifest.json)")
    if len(lines) > MAX_LINES:
        lines = [*lines[: MAX_LINES - 1], "... (see summary.json)"]
    return lines


class StepLog:
    """One line per finished step with its elapsed time, for logs and pipes (a terminal has
    the progress bar): ``with log.step("inverse dynamics"): ...`` writes
    ``inverse dynamics: 12.3 s``. Steps shorter than ``min_s`` [s] are not shown.

    Parameters
    ----------
    write : callable(str), optional
        Where the lines go (None: nowhere).
    min_s : float
        Shortest step shown [s].
    """

    def __init__(self, write=None, *, min_s: float = 2.0):
        self.write, self.min_s = write, float(min_s)

    def step(self, what: str):
        from contextlib import contextmanager
        from time import perf_counter

        @contextmanager
        def _step():
            t0 = perf_counter()
            yield
            raise_if_interrupted()
            dt = perf_counter() - t0
            if self.write is not None and dt >= self.min_s:
                self.write(f"{what}: {dt:.1f} s")

        return _step()


_NO_STEPS = StepLog()


def _blocked_inverse(model, traj, wrench_ext, friction, keep_history, update, done, total):
    """inverse_dynamics over blocks of BLOCK samples (progress after each), concatenated."""
    from ..solver import concatenate

    N = traj.t.size
    if keep_history or update is None or N <= BLOCK:
        r = inverse_dynamics(
            model,
            traj.q,
            traj.qd,
            traj.qdd,
            wrench_ext=wrench_ext,
            friction=friction,
            keep_history=keep_history,
            t=traj.t,
        )
        if update is not None:
            update(done + N, total)
        return r
    we = None if wrench_ext is None else np.asarray(wrench_ext, float)
    parts = []
    for a in range(0, N, BLOCK):
        b = min(a + BLOCK, N)
        w = we[a:b] if we is not None and we.ndim == 2 else we
        parts.append(
            inverse_dynamics(
                model,
                traj.q[a:b],
                traj.qd[a:b],
                traj.qdd[a:b],
                wrench_ext=w,
                friction=friction,
                t=traj.t[a:b],
            )
        )
        update(done + b, total)
    return concatenate(parts)


def run_dynamics(
    model,
    traj,
    wrench_ext,
    out,
    *,
    friction: bool = True,
    keep_history: bool = False,
    console=None,
    summary_file: bool = False,
    table_format: str = "csv",
    figures: dict | None = None,
    steps: StepLog | None = None,
) -> dict:
    """Inverse dynamics with and without friction: dynamics.csv, dynamics_frictionless.csv
    (with their column guides), the actuator-force figure (``actuator_forces.png``, or the
    stem ``figures["drive_forces"]``) and a summary (also written as ``summary.json`` when
    ``summary_file``).

    A rich progress bar is shown on ``console`` when it is a terminal; ``steps``
    (:class:`StepLog`) gets one line per long step. The summary has the ``checks`` of
    :func:`dynamics_checks`. Returns the summary with the two results under ``"results"``
    (not JSON) for callers that draw more figures.
    """
    names = _figures(figures)
    steps = steps or _NO_STEPS
    _need_samples(traj, "dynamics")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mech = mechanism_for(model)
    kin = mech.inverse(traj.q, traj.qd, traj.qdd)
    N = traj.t.size
    update, ctx = progress_bar(console, 2 * N, "inverse dynamics")
    upd = None if console is None or not console.is_terminal else update
    with ctx:
        what = "inverse dynamics, friction-converged" if friction else "inverse dynamics"
        with steps.step(f"{what} ({N} samples)"):
            res = _blocked_inverse(model, traj, wrench_ext, friction, keep_history, upd, 0, 2 * N)
        with steps.step(f"inverse dynamics, frictionless ({N} samples)"):
            first = _blocked_inverse(model, traj, wrench_ext, False, False, upd, N, 2 * N)
    with steps.step("tables and figure"):
        write_table(out / "dynamics.csv", res.to_table(traj.t), format=table_format)
        if friction:
            write_table(
                out / "dynamics_frictionless.csv", first.to_table(traj.t), format=table_format
            )
        rev = [zero_crossings(traj.t, kin.ld[:, i]).tolist() for i in range(kin.ld.shape[1])]
        plot_drive_forces(
            traj.t, first, res, out / f"{names['drive_forces']}.png", reversals=rev, model=model
        )
    summary = dynamics_summary(traj.t, first, res)
    summary["checks"] = dynamics_checks(model, traj, res, first, kin)
    summary["reversal_times_s"] = rev
    summary["friction"] = friction
    summary["samples"] = int(traj.t.size)
    summary["trajectory"] = {"name": traj.name, **(traj.params or {})}
    if summary_file:
        write_summary(out / "summary.json", summary)
    summary["results"] = (first, res, kin)
    return summary


def progress_bar(console, total, description):
    """A rich progress bar (a no-op without a console or when it is not a terminal, e.g. in
    CI logs) -> (update callable, context)."""
    if console is None or not console.is_terminal:
        return (lambda k, K: raise_if_interrupted()), nullcontext()
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    prog = Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        TextColumn("{task.completed}/{task.total}"),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )
    task = prog.add_task(description, total=total)

    def update(k, K):
        raise_if_interrupted()
        prog.update(task, completed=k)

    return update, prog


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"


class ProgressLines:
    """Progress as plain lines, for a log or a pipe: one line after the first piece of work
    (an early ETA), then each time another ``every`` of the work is done, and at the end, with
    the elapsed time and the ETA.

    Call the object with (done, total) after each piece of work.
    """

    def __init__(self, what: str, stream, *, every: float = 0.05, clock=None):
        import time

        self.what, self.stream, self.every = what, stream, every
        self.clock = clock or time.monotonic
        self.start = self.clock()
        self.next = every
        self.first = True

    def __call__(self, done: int, total: int) -> None:
        raise_if_interrupted()
        frac = done / total if total else 1.0
        if frac < self.next and done < total and not self.first:
            return
        self.first = False
        while self.next <= frac:
            self.next += self.every
        el = self.clock() - self.start
        eta = el * (total - done) / done if done else float("nan")
        self.stream.write(
            f"{self.what}: {100 * frac:3.0f}% ({done}/{total}), elapsed {_clock(el)}, "
            + (f"ETA {_clock(eta)}" if done < total else "done")
            + "\n"
        )
        self.stream.flush()


def progress_reporter(total: int, what: str, *, stream=None, every: float = 0.05):
    """Progress of a long run on stderr -> (update callable(done, total), context): a rich bar
    with the elapsed time and the ETA on a terminal, else :class:`ProgressLines` (a line per
    ``every`` of the work)."""
    import sys

    stream = sys.stderr if stream is None else stream
    if getattr(stream, "isatty", lambda: False)():
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        prog = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            TextColumn("{task.completed}/{task.total}"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=Console(file=stream),
            transient=True,
        )
        task = prog.add_task(what, total=total)
        return (lambda k, K: prog.update(task, completed=k)), prog
    return ProgressLines(what, stream, every=every), nullcontext()


COMPENSATIONS = ("none", "model", "identified", "adaptive", "both", "all")


def control_cases(compensation: str) -> tuple[str, ...]:
    """Controller names compared for ``--compensation``: ``none`` (feedforward PD without
    friction), ``model`` (with the model's friction), ``identified`` (with identified friction),
    ``adaptive`` (friction adapted online), ``both`` (PD and the first two, the paper's cases),
    ``all`` (every one)."""
    cases = {
        "none": ("feedforward_pd",),
        "model": ("feedforward_pd_friction",),
        "identified": ("identified",),
        "adaptive": ("adaptive_pd",),
        "both": ("pd", "feedforward_pd", "feedforward_pd_friction"),
        "all": ("pd", "feedforward_pd", "feedforward_pd_friction", "identified", "adaptive_pd"),
    }
    if compensation not in cases:
        raise InputError(f"unknown compensation '{compensation}' (known: {', '.join(cases)})")
    return cases[compensation]


def identify_from_plant(model, traj, plant, wrench_ext, *, duration: float = 1.0):
    """The model with friction coefficients identified on the plant's drive forces over the
    first ``duration`` s of ``traj`` (the plant's inverse dynamics at the desired motion: what
    a force-sensing test run would measure at good tracking), by :func:`identify`.

    Returns
    -------
    (Model, dict)
        The identified model and the identification summary (JSON-ready).
    """
    import tomllib

    from ..model import build_model
    from .identify import identify

    first = traj.until(min(duration, float(traj.t[-1] - traj.t[0])))
    if plant.laws is None:
        raise InputError("identified compensation needs a plant with friction")
    tau = inverse_dynamics(
        model, first.q, first.qd, first.qdd, wrench_ext=wrench_ext, laws=plant.laws, t=first.t
    ).tau
    res = identify(model, first, tau, wrench_ext=wrench_ext, groups="type")
    text = res.identified_model_toml(model)
    return build_model(tomllib.loads(text), f"{model.source} (identified)"), res.to_json()


def run_control(
    model,
    traj,
    out,
    *,
    gains: Gains,
    compensation: str = "both",
    wrench_ext=None,
    plant=None,
    method: str = "verlet",
    dt_plant: float = 1e-4,
    console=None,
    summary_file: bool = False,
    backend: str = "numpy",
    identified_model=None,
    table_format: str = "csv",
    figures: dict | None = None,
    coordinates=None,
) -> dict:
    """Closed-loop study: control.csv (+ guide), the tracking figures and the error table.

    Parameters
    ----------
    model : Model
    traj : Trajectory
        Desired motion at the controller rate.
    out : Path
        Output folder.
    gains : Gains
        PD gains in the units of q.
    compensation : str
        Which controllers (:func:`control_cases`).
    wrench_ext : ndarray (6,), optional
        Process load [N, N·m] (default: the model's).
    plant : Plant, optional
        The simulated machine (default :func:`pkmdyn.sim.true_friction_plant`).
    method : str
        Plant integrator.
    dt_plant : float
        Plant step [s].
    console : rich Console, optional
        Progress and the error table.
    summary_file : bool
        Also write summary.json.
    backend : {"numpy", "numba"}
        The simulation backend (:func:`pkmdyn.sim.simulate`).
    table_format : {"csv", "parquet"}
        Format of control.csv.
    identified_model : Model, optional
        The model with identified friction (``identified.toml`` of ``pkmdyn identify``) for
        the ``identified`` controller; default: identified from the plant
        (:func:`identify_from_plant`).
    figures : dict, optional
        File stems of the figures (keys ``tracking``, ``tracking_errors`` of :data:`FIGURES`;
        default ``tracking.png``, ``tracking_errors.png``).
    coordinates : sequence of str, optional
        The coordinates drawn (default: every one; angles in degrees, lengths in mm).
    """
    names_fig = _figures(figures)
    _need_samples(traj, "control", 2)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    if wrench_ext is None:
        wrench_ext = model.wrench_ext
    names = control_cases(compensation)
    if plant is None:
        plant = true_friction_plant(model)
    ctrls, ident = [], None
    for n in names:
        if n == "identified":
            ident_model, ident = identified_model, None
            if ident_model is None:
                ident_model, ident = identify_from_plant(model, traj, plant, wrench_ext)
            c = make_controller(
                "feedforward_pd_friction", ident_model, traj, gains=gains, wrench_ext=wrench_ext
            )
            ctrls.append(dataclasses.replace(c, name="identified"))
        else:
            ctrls.append(make_controller(n, model, traj, gains=gains, wrench_ext=wrench_ext))
    update, ctx = progress_bar(console, traj.t.size, "simulating the closed loop")
    with ctx:
        sim = simulate(
            plant,
            ctrls,
            traj,
            wrench_ext=wrench_ext,
            method=method,
            dt_plant=dt_plant,
            progress=update,
            backend=backend,
        )
    write_table(out / "control.csv", sim.to_table(), format=table_format)
    plot_tracking(model, sim, out, names_fig, coordinates)
    metrics = sim.metrics()
    table: dict = {
        "cases": metrics,
        "method": sim.method,
        "dt_plant_s": sim.dt_plant,
        "gains": {"kp": list(gains.kp), "kv": list(gains.kv)},
        "plant": plant.describe(),
        "backend": backend,
        "saturation": sim.saturation() if hasattr(sim, "saturation") else {},
    }
    if ident is not None:
        table["identified"] = ident
    if "feedforward_pd" in metrics and "feedforward_pd_friction" in metrics:
        un, co = metrics["feedforward_pd"], metrics["feedforward_pd_friction"]
        table["reduction_percent"] = {
            c: 100.0 * (1 - _max(co[c]) / _max(un[c])) if _max(un[c]) > 0 else 0.0 for c in un
        }
    if "feedforward_pd" in metrics:
        un = metrics["feedforward_pd"]
        table["reduction_percent_by_controller"] = {
            name: {
                c: 100.0 * (1 - _max(m[c]) / _max(un[c])) if _max(un[c]) > 0 else 0.0 for c in un
            }
            for name, m in metrics.items()
            if name not in ("pd", "feedforward_pd")
        }
    table["trajectory"] = {"name": traj.name, **(traj.params or {})}
    if summary_file:
        write_summary(out / "summary.json", table)
    if console is not None:
        print_control_table(console, table)
    return table


def plot_tracking(model, sim, out, figures=None, coordinates=None) -> list[Path]:
    """The tracking figures of a simulation: the coordinates (desired and simulated, with the
    compensated − uncompensated difference) and their errors, one panel per coordinate, angles
    in degrees and lengths in millimetres. Plain PD stays in the CSV and the table; the figures
    compare the feedforward cases. Returns the PNGs written."""
    names = _figures(figures)
    mech = mechanism_for(model)
    coords = list(mech.coordinates)
    pick = list(coordinates) if coordinates is not None else coords
    unknown = [c for c in pick if c not in coords]
    if unknown:
        raise InputError(f"coordinates: unknown {unknown} (known: {', '.join(coords)})")
    idx = [coords.index(c) for c in pick]
    scale = np.array([np.rad2deg(1.0) if mech.coordinate_units[i] == "rad" else 1e3 for i in idx])
    units = ["deg" if mech.coordinate_units[i] == "rad" else "mm" for i in idx]
    qd = sim.q_d[:, idx] * scale
    shown = [n for n in sim.names if n != "pd"] or list(sim.names)
    cases = {n: sim.q[sim.names.index(n)][:, idx] * scale for n in shown}
    return [
        plot_control(
            sim.t, qd, cases, Path(out) / f"{names[key]}.png", error=err, labels=pick, units=units
        )
        for key, err in (("tracking", False), ("tracking_errors", True))
    ]


def _max(m: dict) -> float:
    return m.get("max_deg", m.get("max_m", 0.0))


def print_control_table(console, table) -> None:
    """The tracking-error table on a rich console (angles in degrees, lengths in metres)."""
    from rich.table import Table

    cases = table["cases"]
    coords = list(next(iter(cases.values())))
    tb = Table(title="tracking error (max and RMS of |q - q_d|)")
    tb.add_column("controller")
    for c in coords:
        unit = "deg" if "max_deg" in cases[next(iter(cases))][c] else "m"
        tb.add_column(f"max {c} \\[{unit}]")
        tb.add_column(f"RMS {c} \\[{unit}]")
    for name, m in cases.items():
        row = [name]
        for c in coords:
            vals = list(m[c].values())
            row += [f"{vals[0]:.4g}", f"{vals[1]:.4g}"]
        tb.add_row(*row)
    if "reduction_percent" in table:
        row = ["reduction of max %"]
        for c in coords:
            row += [f"{table['reduction_percent'][c]:.1f}", ""]
        tb.add_row(*row)
    console.print(tb)


#: bytes per sample kept by :func:`stream_dynamics` besides the trajectory (one block at a
#: time); the trajectory itself holds 3 nq + 1 floats per sample
STREAM_BLOCK = 16_384
#: largest number of samples drawn in the streamed run's actuator-force figure
STREAM_PLOT_POINTS = 20_000


class _Decimated:
    """Every k-th sample of the actuator forces, for the figure of a streamed run."""

    def __init__(self, step: int, actuators):
        self.step, self.actuators, self.t, self.tau = step, tuple(actuators), [], []

    def add(self, a: int, t: np.ndarray, tau: np.ndarray) -> None:
        k = np.arange(-a % self.step, t.size, self.step)
        self.t.append(t[k])
        self.tau.append(tau[k])

    def done(self):
        self.t, self.tau = np.concatenate(self.t), np.concatenate(self.tau)
        return self


def stream_dynamics(
    model,
    traj,
    wrench_ext,
    out,
    *,
    friction: bool = True,
    outputs: str = "all",
    backend: str = "numpy",
    block: int = STREAM_BLOCK,
    update=None,
    figures: dict | None = None,
) -> dict:
    """:func:`run_dynamics` for any length in constant memory: block by block, each block's
    rows appended to ``dynamics.csv`` (and ``dynamics_frictionless.csv``) as it is solved.

    Parameters
    ----------
    model : Model
    traj : Trajectory or LazyTrajectory
        The motion. A :class:`~pkmdyn.trajectory.LazyTrajectory` is made block by block
        (nothing is kept for all samples; its limits are checked on a coarse grid first, then
        on every block); a Trajectory's arrays are the only thing kept for all samples.
    wrench_ext : ndarray (6,) or (N, 6), or callable, optional
        External wrench on the load body [N, N·m]; a callable ``f(t)`` -> (len(t), 6) is
        evaluated block by block (e.g. :func:`pkmdyn.io.files.load_function`).
    out : Path
        Output folder (existing).
    friction : bool
        Also the friction-converged solution (else frictionless only).
    outputs : {"all", "tau"}
        ``all``: the dynamics.csv layout (every reaction, friction, loads, powers); ``tau``:
        time and actuator forces only.
    backend : {"numpy", "numba"}
        ``numba`` (the compiled :class:`pkmdyn.dynamics.Solver`) supports ``outputs="tau"``.
    block : int
        Samples per block.
    update : callable(done, total), optional
        Progress callback.
    figures : dict, optional
        File stem of the actuator-force figure (key ``drive_forces`` of :data:`FIGURES`).

    Returns
    -------
    dict
        The summary (peak forces with their times, iterations, friction energy, samples),
        JSON-ready.
    """
    from ..io.files import append_rows, write_guides
    from ..table import Table

    if outputs not in ("all", "tau"):
        raise InputError(f"outputs must be 'all' or 'tau', got {outputs!r}")
    if backend not in ("numpy", "numba"):
        raise InputError(f"backend must be 'numpy' or 'numba', got {backend!r}")
    if backend == "numba" and outputs != "tau":
        raise InputError("the numba backend streams actuator forces only: use outputs='tau'")
    _need_samples(traj, "dynamics")
    out = Path(out)
    mech = mechanism_for(model)
    N = traj.size
    lazy = isinstance(traj, LazyTrajectory)
    if lazy:
        traj.precheck()
    we = None if wrench_ext is None or callable(wrench_ext) else np.asarray(wrench_ext, float)
    cases = [("friction", True), ("frictionless", False)] if friction else [("frictionless", False)]
    files = {
        "friction": out / "dynamics.csv",
        "frictionless": out / ("dynamics_frictionless.csv" if friction else "dynamics.csv"),
    }
    solver = None
    if backend == "numba":
        from ..dynamics import Solver

        solver = Solver(model, backend="numba")
    step = max(1, -(-N // STREAM_PLOT_POINTS))
    acc = {
        name: {
            "peak": np.zeros(mech.na),
            "t_peak": np.zeros(mech.na),
            "signed": np.zeros(mech.na),
            "iterations": 1,
            "energy": 0.0,
            "last_power": None,
            "plot": _Decimated(step, model.actuators),
        }
        for name, _ in cases
    }
    handles, tables = {}, {}
    rev = [[] for _ in range(mech.na)]
    last_ld = last_t = None
    try:
        for a in range(0, N, block):
            b = min(a + block, N)
            t, q, qd, qdd = traj.block(a, b)
            if callable(wrench_ext):
                w = wrench_ext(t)
            else:
                w = we[a:b] if we is not None and we.ndim == 2 else we
            kin = mech.inverse(q, qd, qdd)
            if lazy:
                traj.check(kin, t, a)
            ld = kin.ld
            del kin
            lds = ld if last_ld is None else np.vstack([last_ld, ld])
            ts = t if last_ld is None else np.r_[last_t, t]
            for i in range(mech.na):
                rev[i] += [x for x in zero_crossings(ts, lds[:, i]).tolist() if x not in rev[i]]
            last_ld, last_t = ld[-1:], t[-1]
            for name, fr in cases:
                s = acc[name]
                if solver is not None:
                    tau = solver.inverse(q, qd, qdd, w, friction=fr)
                    tb = Table()
                    tb.add("t", t, "s", "time")
                    for i, act in enumerate(model.actuators):
                        tb.add(
                            f"tau{i + 1}",
                            tau[:, i],
                            "N",
                            f"actuator force of {act} along its axis, + pushes the platform away",
                        )
                else:
                    res = inverse_dynamics(
                        model,
                        q,
                        qd,
                        qdd,
                        wrench_ext=w,
                        friction=fr,
                        t=t,
                    )
                    tau = res.tau
                    s["iterations"] = max(s["iterations"], int(res.iterations.max()))
                    power = res.friction_power.sum(axis=1)
                    if s["last_power"] is not None:
                        power_t = np.r_[s["last_power"][1], power]
                        s["energy"] -= float(np.trapezoid(power_t, np.r_[s["last_power"][0], t]))
                    else:
                        s["energy"] -= float(np.trapezoid(power, t))
                    s["last_power"] = (t[-1], power[-1])
                    tb = res.to_table(t)
                    if outputs == "tau":
                        keep = ["t", *(f"tau{i + 1}" for i in range(mech.na))]
                        tb = Table({k: tb.columns[k] for k in keep}, {k: tb.guide[k] for k in keep})
                if name not in handles:
                    handles[name] = files[name].open("w")
                    handles[name].write(",".join(tb.names) + "\n")
                    tables[name] = tb
                append_rows(handles[name], tb)
                k = np.argmax(np.abs(tau), axis=0)
                big = np.abs(tau[k, range(mech.na)]) > s["peak"]
                s["peak"][big] = np.abs(tau[k, range(mech.na)])[big]
                s["signed"][big] = tau[k, range(mech.na)][big]
                s["t_peak"][big] = t[k][big]
                s["plot"].add(a, t, tau)
            if update is not None:
                update(b, N)
    finally:
        for h in handles.values():
            h.close()
    for name in handles:
        write_guides(files[name], tables[name])
    summary: dict = {
        "samples": int(N),
        "friction": friction,
        "streamed": True,
        "outputs": outputs,
        "backend": backend,
    }
    for name, s in acc.items():
        summary[name] = {
            "max_drive_force_N": float(s["peak"].max()),
            "drive_force_peaks": [
                {"actuator": act, "tau_N": float(s["signed"][i]), "t_s": float(s["t_peak"][i])}
                for i, act in enumerate(model.actuators)
            ],
        }
        if backend == "numpy":
            summary[name]["iterations"] = int(s["iterations"])
            summary[name]["friction_energy_J"] = float(s["energy"])
    summary["reversal_times_s"] = [sorted(r) for r in rev]
    summary["trajectory"] = {"name": traj.name, **(traj.params or {})}
    plots = {n: acc[n]["plot"].done() for n, _ in cases}
    final = plots.get("friction", plots["frictionless"])
    plot_drive_forces(
        final.t,
        plots["frictionless"],
        final,
        out / f"{_figures(figures)['drive_forces']}.png",
        reversals=summary["reversal_times_s"],
        model=model,
    )
    return summary
