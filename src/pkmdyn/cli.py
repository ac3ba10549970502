"""The ``pkmdyn`` command line: a thin layer over the public API.

Every command prints a one-line ``error: ...`` and exits with status 2 on bad input or an OS
error (130 when interrupted); no traceback reaches the user. Every command writes its folder
as a transaction (:func:`pkmdyn.io.outputs.output_folder`): complete with ``manifest.json``,
or the previous contents untouched.
"""

from __future__ import annotations

import math
import os
import sys
from contextlib import nullcontext
from enum import Enum
from pathlib import Path

import numpy as np
import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from .errors import InputError, PkmdynError

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    help="Dynamics and control of parallel kinematic machines with load-dependent "
    "joint friction (SI units throughout).",
)
model_app = typer.Typer(no_args_is_help=True, rich_markup_mode=None, help="Inspect models.")
export_app = typer.Typer(
    no_args_is_help=True, rich_markup_mode=None, help="Export models to other tools."
)
import_app = typer.Typer(
    no_args_is_help=True, rich_markup_mode=None, help="Import models from other tools."
)
app.add_typer(model_app, name="model")
app.add_typer(export_app, name="export")
app.add_typer(import_app, name="import")


def _announce_compile(mode) -> None:
    """One stderr line before the numba kernels are compiled for the first time (about a
    minute on two cores: 62 s measured; later runs load them from the cache in about a
    second)."""
    from ._jit import CACHE_DIR

    if mode != "quiet" and not (CACHE_DIR.is_dir() and any(CACHE_DIR.iterdir())):
        sys.stderr.write(
            f"note: compiling the numba kernels (first use of this version, about a minute; "
            f"cached in {CACHE_DIR})\n"
        )


def _pipe_width() -> int | None:
    """Console width: the terminal's, or wide when piped (tables are never cut to 80
    columns in a log); ``COLUMNS`` wins when set."""
    if sys.stdout.isatty() or os.environ.get("COLUMNS"):
        return None
    return 1000


console = Console(highlight=False, width=_pipe_width())


_TRAJ_HELP = (
    "trajectory CSV: t [s] and the mechanism's coordinates q or task coordinates "
    "(default: the model's built-in path)"
)


class OnOff(str, Enum):
    on = "on"
    off = "off"


STREAM_SAMPLES = 200_000


class Outputs(str, Enum):
    all = "all"
    tau = "tau"


class TableFormat(str, Enum):
    csv = "csv"
    parquet = "parquet"


class Backend(str, Enum):
    numpy = "numpy"
    numba = "numba"


class Compensation(str, Enum):
    none = "none"
    model = "model"
    identified = "identified"
    adaptive = "adaptive"
    both = "both"
    all = "all"


class Study(str, Enum):
    tracking = "tracking"
    drift = "drift"


_SMOOTH_HELP = (
    "smooth the trajectory file's positions with a Savitzky-Golay filter of this -3 dB "
    "cutoff [Hz] before differentiating (needed for measured or rounded positions)"
)


def _load(model: str):
    """A preset, a TOML model file or an MJCF (.xml) file (imported from MuJoCo XML)."""
    if Path(model).suffix.lower() == ".xml":
        from .io.mjcf_import import load_mjcf

        return load_mjcf(model)
    from .mechanisms import load_model

    return load_model(model)


def _positive(option: str, value: float | None, *, zero: bool = False) -> None:
    """InputError unless ``value`` (when given) is finite and > 0 (>= 0 with ``zero``)."""
    if value is None:
        return
    if not math.isfinite(value) or value < 0 or (value == 0 and not zero):
        need = ">= 0" if zero else "> 0"
        raise InputError(f"{option} must be finite and {need}, got {value}")


def _default_duration(model) -> float:
    """Length [s] of the model's default built-in path (at its own dt; not sampled when the
    mechanism makes paths block by block)."""
    from .mechanisms import default_path

    return default_path(model, lazy=True).duration


def _check_dt(model, dt: float | None, trajectory: Path | None) -> int | None:
    """Check --dt; the number of samples of the built-in path it gives (None for a file)."""
    _positive("--dt", dt)
    if trajectory is not None:
        if dt is not None:
            raise InputError(
                "--dt samples the built-in path; a --trajectory file has its own times"
            )
        return None
    if dt is None:
        return None
    length = _default_duration(model)
    if dt > length:
        raise InputError(f"--dt {dt:g} s is longer than the trajectory ({length:g} s)")
    return int(math.floor(length / dt + 1e-9)) + 1


def _trajectory(
    model, trajectory: Path | None, dt: float | None, smooth: float | None = None, *, lazy=False
):
    """The trajectory file, or the model's default built-in path sampled every dt [s] (with
    ``lazy``, made block by block when the mechanism can)."""
    from .io import read_trajectory
    from .mechanisms import default_path

    _positive("--smooth", smooth)
    if trajectory is None:
        if smooth is not None:
            raise InputError("--smooth applies to a --trajectory file (the built-in path is exact)")
        return default_path(model, dt=dt, lazy=lazy)
    return read_trajectory(trajectory, model, smooth_hz=smooth)


def _wrench(model, traj, wrench: list[float] | None, load: Path | None):
    from .io import read_load_csv
    from .io.files import check_wrench, load_function
    from .trajectory import LazyTrajectory

    if wrench is not None and all(w is None for w in wrench):
        wrench = None
    if wrench and load:
        raise PkmdynError("give either --wrench or --load, not both")
    if load is not None:
        if isinstance(traj, LazyTrajectory):  # interpolated block by block
            return load_function(load, float(traj.times(np.array([0]))[0]), traj.last)
        return read_load_csv(load, traj.t)
    if wrench:
        if len(wrench) != 6:
            raise PkmdynError(f"--wrench takes 6 numbers FX FY FZ MX MY MZ, got {len(wrench)}")
        check_wrench(wrench, "--wrench")
        return np.asarray(wrench, float)
    return model.wrench_ext


def _info(command: str, traj=None, **options) -> dict:
    """The run record of manifest.json: command, options and the trajectory's parameters."""
    info: dict = {"command": command, "options": _jsonable(options)}
    if traj is not None:
        info["trajectory"] = {"name": traj.name, "samples": int(traj.size), **(traj.params or {})}
    return info


def _jsonable(d: dict) -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, Enum):
            v = v.value
        elif isinstance(v, Path):
            v = str(v)
        elif isinstance(v, (list, tuple)):
            v = list(v)
        out[k] = v
    return out


def _print_json(obj, what: str) -> None:
    from .io.outputs import dumps_json

    console.print(dumps_json(obj, what), soft_wrap=True, markup=False)


def _check_memory(model, n: int, *, stream: bool = False, lazy: bool = False) -> None:
    from .io.outputs import check_memory
    from .studies.common import dynamics_memory

    check_memory(
        dynamics_memory(model, n, stream=stream, lazy=lazy),
        f"dynamics of {n} samples" + (" (streamed)" if stream else ""),
        hint="use a larger --dt or split the trajectory into shorter files"
        + ("" if stream else ", or --stream"),
    )


#: bytes of one written CSV row per column, an upper estimate (17 digits, sign, exponent, comma)
CSV_BYTES_PER_VALUE = 24


def _check_disk(out, model, n: int, *, friction: bool, outputs: str) -> None:
    """InputError before a run whose tables cannot fit on the disk of ``out`` (estimated from
    the columns and the rows): a bounded-memory run of 1e12 samples is refused here, not after
    hours of writing."""
    import shutil

    from .errors import InputError

    cols = 1 + model.topology.n_act
    if outputs == "all":
        cols += 12 * model.topology.nj
    need = CSV_BYTES_PER_VALUE * cols * n * (2 if friction else 1)
    folder = Path(out).resolve()
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if need > free:
        raise InputError(
            f"dynamics of {n} samples writes about {need / 1e9:.3g} GB of tables, and "
            f"{folder} has {free / 1e9:.3g} GB free: use a larger --dt or --outputs tau"
        )


def _progress(total: int, what: str):
    """A rich progress bar on a terminal, nothing otherwise: (update, context)."""
    from contextlib import nullcontext

    if not console.is_terminal:
        return None, nullcontext()
    from .studies.common import progress_bar

    return progress_bar(console, total, what)


_JSON_HELP = "print the summary as JSON on stdout (nothing else there)"
_QUIET_HELP = "print nothing on success (errors still go to stderr)"


def _mode(as_json: bool, quiet: bool) -> str:
    """``"json"``, ``"quiet"`` or ``"human"``; InputError for both flags."""
    if as_json and quiet:
        raise InputError("give either --json or --quiet, not both")
    return "json" if as_json else "quiet" if quiet else "human"


def _steps(mode: str):
    """One line per long step with its elapsed time on stderr when stdout is not a terminal
    (a terminal has the progress bar); none with --quiet."""
    from .studies.common import StepLog

    if mode == "quiet" or (mode == "human" and console.is_terminal):
        return StepLog()
    err = Console(stderr=True, highlight=False, width=_pipe_width())
    return StepLog(lambda line: err.print(line, markup=False, soft_wrap=True))


def _emit(mode: str, summary, lines, what: str) -> None:
    """The result of a command: ``lines`` for people, the JSON of ``summary`` with --json,
    nothing with --quiet."""
    if mode == "json":
        from .io.outputs import dumps_json

        sys.stdout.write(dumps_json(summary, what) + "\n")
    elif mode == "human":
        for line in lines:
            console.print(line, markup=False, soft_wrap=True)


def _version(value: bool):
    if value:
        from ._version import __version__

        console.print(f"pkmdyn {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="print the version and exit"
    ),
):
    """Dynamics and control of parallel kinematic machines with load-dependent joint friction
    (SI units throughout)."""


@model_app.command("list")
def model_list():
    """List the built-in presets, one line each."""
    from .model import load_model, preset_names

    for name in preset_names():
        m = load_model(name)
        console.print(f"{name:10s} {m.mechanism:8s} {escape(m.description)}")


@model_app.command("check")
def model_check(
    name: str = typer.Argument(..., help="preset name or TOML file"),
    as_json: bool = typer.Option(False, "--json", help="print the report as JSON"),
):
    """Check a model: degrees of freedom (Grübler and the actual rank of the loop closure),
    cut joints, statically indeterminate directions, the closure residual at the reference."""
    from .mechanisms.generic import check_report

    m = _load(name)
    if m.kintree is None:
        raise InputError(f"{m.source}: no [kinematics] section to check")
    rep = check_report(m)
    if as_json:
        from .io.outputs import dumps_json

        sys.stdout.write(dumps_json(rep, "model_check") + "\n")
        return
    ok = not rep["redundant"] and rep["dof"] == len(rep["actuators"])
    console.print(f"[bold]{escape(rep['model'])}[/bold] ({escape(rep['source'])})")
    lines = [
        f"degrees of freedom: {rep['dof']} (rank of the loop closure at the reference), "
        f"Grübler-Kutzbach {rep['grubler']}",
        f"bodies {rep['bodies']}, tree coordinates {rep['tree_coordinates']}, closure rows "
        f"{rep['closure_rows']} of rank {rep['closure_rank']}",
        f"cut joints: {', '.join(rep['cut_joints']) or 'none'}",
        f"coordinates: {', '.join(rep['coordinates'])}; actuators: {', '.join(rep['actuators'])}",
        f"closure residual at the reference: {rep['reference_residual']:.3g} (m, direction "
        "cosines)",
    ]
    if rep["redundant"]:
        lines.append(
            f"redundant: {len(rep['redundant'])} constraint directions are statically "
            "indeterminate (their reactions are not unique):"
        )
        lines += [f"  {r}" for r in rep["redundant"]]
    lines.append(f"reactions: {rep['solver']}")
    lines.append("check: ok" if ok else "check: NOT a determinate machine (see above)")
    for ln in lines:
        console.print(escape(ln), soft_wrap=True)


@model_app.command("show")
def model_show(
    name: str = typer.Argument("lomp", help="preset name or TOML file"),
    as_json: bool = typer.Option(False, "--json", help="print the resolved model as JSON"),
):
    """Print the resolved model: bodies (mass kg, COM m, inertia kg·m², frame) and joints."""
    from .model import model_to_dict

    m = _load(name)
    d = model_to_dict(m)
    if as_json:
        from .io.outputs import dumps_json

        sys.stdout.write(dumps_json(d, "model") + "\n")
        return
    console.print(f"[bold]{escape(m.name)}[/bold] ({m.mechanism}) — {escape(m.description)}")
    console.print(
        escape(
            f"source: {m.source}; gravity {[float(g) for g in m.gravity]} m/s²; "
            f"moving mass {m.total_mass:.3f} kg"
        )
    )
    tb = Table(title="bodies (COM and inertia about the COM in the body frame)")
    for c in ("body", "mass kg", "COM m", "inertia kg·m² (rows)", "frame", "assumed"):
        tb.add_column(c)
    for b in d["bodies"]:
        inert = np.array(b["inertia_kg_m2"])
        tb.add_row(
            b["name"],
            f"{b['mass_kg']:.4g}",
            escape(str(np.round(b["com_m"], 5).tolist())),
            escape("\n".join(str(r) for r in np.round(inert, 5).tolist())),
            escape(b["frame"]),
            "yes" if any(p["assumed"] for p in b["parts"]) else "",
        )
    console.print(tb)
    tj = Table(title="joints (parent -> child; centre in the parent frame, m)")
    for c in ("joint", "type", "parent -> child", "centre m", "axes", "friction", "limits"):
        tj.add_column(c)
    for j in d["joints"]:
        axes = {k: j[k] for k in ("axis", "axis1_parent", "axis2_child") if j[k] is not None}
        f = j["friction"]
        fr = (
            ""
            if f is None
            else (
                f"mu_c {f['mu_c']}, mu_v {f['mu_v_N_s_per_m']} N·s/m"
                + (f", r {f['radius_m']} m" if f["radius_m"] else "")
            )
        )
        lim = ", ".join(f"{k} {v}" for k, v in j["limits"].items() if v is not None)
        tj.add_row(
            j["name"],
            j["type"] + (" (actuated)" if j["actuated"] else ""),
            f"{j['parent']} -> {j['child']}",
            escape(str(np.round(j["centre_parent_m"], 5).tolist())),
            escape("; ".join(f"{k} {np.round(v, 4).tolist()}" for k, v in axes.items())),
            fr,
            lim,
        )
    console.print(tj)
    if m.assumptions:
        console.print("[bold]assumed (not in the paper):[/bold]")
        for a in m.assumptions:
            console.print(f"  - {escape(a)}")


@app.command()
def kinematics(
    trajectory: Path = typer.Option(None, help=_TRAJ_HELP),
    out: Path = typer.Option(..., help="output folder"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    dt: float = typer.Option(None, help="sampling step of the built-in path [s]"),
    smooth: float = typer.Option(None, help=_SMOOTH_HELP),
    table_format: TableFormat = typer.Option(TableFormat.csv, "--format", help="table files"),
    as_json: bool = typer.Option(False, "--json", help=_JSON_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """Kinematics along a trajectory: kinematics.csv (+ column guide) and a PNG."""
    from .io.outputs import output_folder
    from .studies import run_kinematics

    mode = _mode(as_json, quiet)
    m = _load(model)
    _check_dt(m, dt, trajectory)
    traj = _trajectory(m, trajectory, dt, smooth)
    info = _info("kinematics", traj, model=model, dt=dt, smooth_hz=smooth)
    with output_folder(out, info=info) as o:
        res = run_kinematics(m, traj, o.path, table_format=table_format.value)
    lines = [f"wrote {o.final(res['csv'])} ({traj.t.size} samples), {o.final(res['png'])}"]
    for i, times in enumerate(res["reversals"]):
        lines.append(
            f"actuator {i + 1} velocity reverses at t = "
            + (", ".join(f"{x:.4f}" for x in times) or "never")
            + " s"
        )
    summary = {
        "samples": int(traj.t.size),
        "files": [str(o.final(res["csv"])), str(o.final(res["png"]))],
        "reversal_times_s": res["reversals"],
    }
    _emit(mode, summary, lines, "kinematics summary")


@app.command()
def dynamics(
    trajectory: Path = typer.Option(None, help=_TRAJ_HELP),
    wrench: list[float] = typer.Option(
        None,
        help="constant FX FY FZ MX MY MZ [N, N·m] on the load body at its origin "
        "(default: the model's load)",
        show_default=False,
    ),
    load: Path = typer.Option(None, help="CSV t,fx,fy,fz,mx,my,mz: time-varying wrench at o"),
    friction: OnOff = typer.Option(OnOff.on, help="load-dependent joint friction"),
    out: Path = typer.Option(..., help="output folder"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    dt: float = typer.Option(None, help="sampling step of the built-in path [s]"),
    smooth: float = typer.Option(None, help=_SMOOTH_HELP),
    stream: bool = typer.Option(
        None,
        "--stream/--no-stream",
        help="write the tables block by block in constant memory (default: when the run "
        f"has more than {STREAM_SAMPLES} samples)",
        show_default=False,
    ),
    outputs: Outputs = typer.Option(Outputs.all, help="all reactions, or the actuator forces"),
    backend: Backend = typer.Option(Backend.numpy, help="numba streams actuator forces only"),
    table_format: TableFormat = typer.Option(
        TableFormat.csv, "--format", help="table files (not with --stream)"
    ),
    as_json: bool = typer.Option(False, "--json", help=_JSON_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """Actuator forces and every joint reaction: dynamics.csv, plots and summary.json; prints a
    short summary (peak forces [N], iterations, failed checks first)."""
    from .io.outputs import output_folder
    from .studies import run_dynamics
    from .studies.common import dynamics_text, progress_reporter, stream_dynamics, write_summary
    from .trajectory import LazyTrajectory

    mode = _mode(as_json, quiet)
    steps = _steps(mode)
    m = _load(model)
    n = _check_dt(m, dt, trajectory)
    if n is None and trajectory is None:  # the built-in path at the model's own dt
        step = float(m.defaults.get("dt", 1e-3))
        n = int(math.floor(_default_duration(m) / step + 1e-9)) + 1
    streaming = stream if stream is not None else (n is not None and n > STREAM_SAMPLES)
    # a streamed built-in path is made block by block (and a --load interpolated per block)
    lazy = streaming and trajectory is None
    if n is not None:
        _check_memory(m, n, stream=streaming, lazy=lazy)  # before the path is sampled
    traj = _trajectory(m, trajectory, dt, smooth, lazy=lazy)
    lazy = isinstance(traj, LazyTrajectory)
    if stream is None:
        streaming = traj.size > STREAM_SAMPLES
    _check_memory(m, traj.size, stream=streaming, lazy=lazy)
    if backend != Backend.numpy and outputs == Outputs.all:
        raise PkmdynError(
            "--backend numba writes the actuator forces only: add --outputs tau (every "
            "reaction: the default --backend numpy)"
        )
    if not streaming and (outputs != Outputs.all or backend != Backend.numpy):
        if stream is not None:  # asked for --stream off explicitly
            raise PkmdynError("--outputs tau and --backend numba go with --stream")
        streaming = True  # the streamed tables are byte-identical to an unstreamed run
    if streaming and table_format != TableFormat.csv:
        raise PkmdynError("--stream writes CSV tables only")
    _check_disk(out, m, traj.size, friction=friction == OnOff.on, outputs=outputs.value)
    we = _wrench(m, traj, wrench, load)
    info = _info(
        "dynamics",
        traj,
        model=model,
        dt=dt,
        smooth_hz=smooth,
        friction=friction,
        load=load,
        stream=streaming,
        outputs=outputs,
        backend=backend,
        format=table_format,
    )
    bar = mode == "human"
    if backend != Backend.numpy:
        _announce_compile(mode)
    with output_folder(out, info=info) as o:
        if streaming:
            update, ctx = (
                progress_reporter(traj.size, "inverse dynamics (streamed)")
                if mode != "quiet"
                else (None, nullcontext())
            )
            with ctx:
                summary = stream_dynamics(
                    m,
                    traj,
                    we,
                    o.path,
                    friction=friction == OnOff.on,
                    outputs=outputs.value,
                    backend=backend.value,
                    update=update,
                )
            write_summary(o.path / "summary.json", summary)
        else:
            summary = run_dynamics(
                m,
                traj,
                we,
                o.path,
                friction=friction == OnOff.on,
                console=console if bar else None,
                summary_file=True,
                table_format=table_format.value,
                steps=steps,
            )
            summary.pop("results")
    _emit(mode, summary, dynamics_text(summary, model=m.name, folder=out), "summary")


@app.command()
def control(
    trajectory: Path = typer.Option(None, help=_TRAJ_HELP),
    compensation: Compensation = typer.Option(Compensation.both, help="friction compensation"),
    out: Path = typer.Option(..., help="output folder"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    kp: list[float] = typer.Option(None, help="Kp diagonal, one value per coordinate (units of q)"),
    kv: list[float] = typer.Option(None, help="Kv diagonal, one value per coordinate (units of q)"),
    gains: Path = typer.Option(None, help="TOML file with kp = [..] and kv = [..]"),
    noise: float = typer.Option(0.0, help="measurement noise std on q [rad, m]"),
    quantisation: float = typer.Option(0.0, help="encoder resolution on q [rad, m]"),
    seed: int = typer.Option(0, help="random seed for the noise"),
    method: str = typer.Option(
        "verlet", help="plant integrator at 10 kHz: verlet, heun, rk4 or euler"
    ),
    duration: float = typer.Option(None, help="simulate only the first DURATION seconds"),
    smooth: float = typer.Option(None, help=_SMOOTH_HELP),
    plant_file: Path = typer.Option(
        None, "--plant", help="plant description TOML (true friction, drift, limits, delay, sensor)"
    ),
    backend: Backend = typer.Option(Backend.numpy, help="simulation backend"),
    identified: Path = typer.Option(
        None, help="identified.toml (pkmdyn identify) for --compensation identified"
    ),
    table_format: TableFormat = typer.Option(TableFormat.csv, "--format", help="table files"),
    study: Study = typer.Option(
        Study.tracking,
        help="tracking: the trajectory once; drift: the paper circle repeated while the true "
        "friction ramps 1.0->1.5x and 1.0->0.5x (--duration, default 10 s)",
    ),
    as_json: bool = typer.Option(False, "--json", help=_JSON_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """Simulate feedforward-PD control with and without model-based friction compensation;
    prints the tracking-error table (angles in deg, lengths in m)."""
    from .io.files import check_gains
    from .io.outputs import output_folder
    from .sim import Gains, true_friction_plant
    from .studies import run_control

    mode = _mode(as_json, quiet)
    m = _load(model)
    _positive("--duration", duration)
    _positive("--noise", noise, zero=True)
    _positive("--quantisation", quantisation, zero=True)
    if study == Study.drift:
        return _drift_study(m, model, out, duration, method, gains, kp, kv, mode)
    ident_model = None
    if identified is not None:
        if compensation not in (Compensation.identified, Compensation.all):
            raise PkmdynError("--identified goes with --compensation identified or all")
        ident_model = _load(str(identified))
    if gains is not None:
        from .io import read_gains

        if kp or kv:
            raise PkmdynError("give either --gains FILE or --kp/--kv, not both")
        kp, kv = read_gains(gains)
    if bool(kp) != bool(kv):
        raise PkmdynError("give both --kp and --kv (or neither, for the model's gains)")
    if not kp:
        g0 = Gains.from_model(m)
        kp, kv = g0.kp, g0.kv
        if not m.control["kp"]:
            sys.stderr.write(
                "note: the model has no [control] gains: using kp = M_kk w^2, kv = 2 zeta w M_kk "
                "(20 Hz, zeta 0.7, joint-space mass matrix at home)\n"
            )
    check_gains(kp, kv, "--kp/--kv" if gains is None else str(gains))
    g = Gains(kp=kp, kv=kv)
    traj = _trajectory(m, trajectory, 1e-3 if trajectory is None else None, smooth)
    if duration is not None:
        traj = traj.until(duration)
    if plant_file is not None:
        from .io.plant_file import read_plant

        if noise or quantisation or seed:
            raise PkmdynError("give the sensor in the --plant file ([sensor]), not --noise etc.")
        plant = read_plant(plant_file, m)
    else:
        plant = true_friction_plant(m, noise=noise, quantisation=quantisation, seed=seed)
    info = _info(
        "control",
        traj,
        model=model,
        compensation=compensation,
        kp=list(kp),
        kv=list(kv),
        noise=noise,
        quantisation=quantisation,
        seed=seed,
        method=method,
        duration=duration,
        smooth_hz=smooth,
        plant=plant_file,
        backend=backend,
    )
    steps = _steps(mode)
    if backend != Backend.numpy:
        _announce_compile(mode)
    with (
        output_folder(out, info=info) as o,
        steps.step(f"closed-loop simulation ({traj.t.size} control instants)"),
    ):
        table = run_control(
            m,
            traj,
            o.path,
            gains=g,
            compensation=compensation.value,
            plant=plant,
            method=method,
            console=console if mode == "human" else None,
            summary_file=True,
            backend=backend.value,
            identified_model=ident_model,
            table_format=table_format.value,
        )
    lines = [f"wrote {out}/ (control.csv, tracking.png, tracking_errors.png, summary.json)"]
    for name, sat in table.get("saturation", {}).items():
        if sat["count"]:
            lines.insert(0, f"FAILED: {name} hit the plant's force limit at {sat['count']} "
                         f"control instants, first at t = {sat['first_t_s']:g} s")  # fmt: skip
    _emit(mode, table, lines, "control table")


def _drift_study(
    m, model: str, out: Path, duration, method: str, gains, kp, kv, mode: str = "human"
) -> None:
    """``control --study drift``: the drift study into ``out`` (drift.csv, drift.png, json)."""
    from .io.outputs import output_folder
    from .sim import Gains
    from .studies.drift import run_drift_study

    if gains is not None or kp or kv:
        raise PkmdynError("the drift study uses the model's [control] gains")
    if not (m.control["kp"] and m.control["kv"]):
        raise PkmdynError(f"model '{m.name}' has no default gains ([control] kp, kv)")
    g = Gains(kp=tuple(m.control["kp"]), kv=tuple(m.control["kv"]))
    info = _info("control --study drift", None, model=model, duration=duration, method=method)
    update, ctx = _progress(1, "drift study") if mode == "human" else (None, nullcontext())
    with output_folder(out, info=info) as o, ctx:
        summary = run_drift_study(
            m,
            o.path,
            duration=duration or 10.0,
            gains=g,
            method=method,
            progress=None if update is None else (lambda k, K: update(k / max(K, 1), 1)),
        )
        summary.pop("_cases", None)
        from .studies.common import write_summary

        write_summary(o.path / "summary.json", summary)
    if mode == "human":
        _print_json(summary, "drift study")
    else:
        _emit(mode, summary, [], "drift study")


@app.command()
def paper(
    out: Path = typer.Option(Path("pkmdyn-paper-study"), help="output folder"),
    dt: float = typer.Option(1e-3, help="sampling step of the dynamics study [s]"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    control_duration: float = typer.Option(None, help="shorten the control study [s]"),
    method: str = typer.Option(
        "verlet", help="plant integrator at 10 kHz: verlet, heun, rk4 or euler"
    ),
    drift: float = typer.Option(
        0.0, help="also the friction-drift study over DRIFT seconds (10: about 20 min) [s]"
    ),
    as_json: bool = typer.Option(False, "--json", help=_JSON_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """Rerun the paper's whole study: figures, CSV, summary.json, report.md and report.html."""
    from .io.outputs import output_folder
    from .studies import run_paper

    mode = _mode(as_json, quiet)
    m = _load(model)
    if m.mechanism != "ups_up":
        raise PkmdynError(
            f"the paper study is the 3-UPS/UP preset lomp's; model '{m.name}' is "
            f"'{m.mechanism}': use pkmdyn report --model {model}"
        )
    _positive("--dt", dt)
    _positive("--control-duration", control_duration)
    length = _default_duration(m)
    if dt > length:
        raise InputError(f"--dt {dt:g} s is longer than the paper circle ({length:g} s)")
    _positive("--drift", drift, zero=True)
    info = _info(
        "paper",
        None,
        model=model,
        dt=dt,
        control_duration=control_duration,
        method=method,
        drift=drift,
    )
    with output_folder(out, info=info) as o:
        summary = run_paper(
            m,
            o.path,
            dt=dt,
            control_duration=control_duration,
            method=method,
            console=console if mode == "human" else None,
            drift_duration=drift,
        )
    lines = [
        f"{r['claim']}: paper {r['paper']}, pkmdyn {r['pkmdyn']} {r['unit']}"
        for r in summary["comparison"]
    ]
    lines.append(f"wrote the study to {out}/ (report.html, summary.json, manifest.json)")
    _emit(mode, summary, lines, "paper summary")


@app.command()
def report(
    out: Path = typer.Option(..., help="output folder"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    trajectory: Path = typer.Option(None, help=_TRAJ_HELP),
    dt: float = typer.Option(None, help="sampling step of the built-in path [s]"),
    smooth: float = typer.Option(None, help=_SMOOTH_HELP),
    control: bool = typer.Option(
        True, "--control/--no-control", help="also the closed-loop study (the model's gains)"
    ),
    control_duration: float = typer.Option(None, help="shorten the control study [s]"),
    method: str = typer.Option(
        "verlet", help="plant integrator at 10 kHz: verlet, heun, rk4 or euler"
    ),
    as_json: bool = typer.Option(False, "--json", help=_JSON_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """A report for any machine: report.html, interactive.html (3-D), figures, tables and
    summary.json along the model's default path or a trajectory file."""
    from .io.outputs import output_folder
    from .studies.report import run_report

    mode = _mode(as_json, quiet)
    m = _load(model)
    n = _check_dt(m, dt, trajectory)
    if n is not None:
        _check_memory(m, n)
    _positive("--control-duration", control_duration)
    traj = _trajectory(m, trajectory, dt, smooth) if trajectory is not None else None
    if traj is not None:
        _check_memory(m, traj.t.size)
    info = _info(
        "report", traj, model=model, dt=dt, smooth_hz=smooth, control=control,
        control_duration=control_duration, method=method,
    )  # fmt: skip
    with output_folder(out, info=info) as o:
        summary = run_report(
            m, o.path, trajectory=traj, dt=dt, control=control,
            control_duration=control_duration, method=method,
            console=console if mode == "human" else None, steps=_steps(mode),
        )  # fmt: skip
    lines = [f"FAILED: {c['message']}" for c in summary["checks"] if not c["ok"]]
    peaks = ", ".join(
        f"{p['actuator']} {p['tau_N']:.1f} N" for p in summary["dynamics"]["drive_force_peaks"]
    )
    lines.append(f"{m.name} along {summary['trajectory']['name']}: peak actuator forces {peaks}")
    if summary["control"] is None:
        lines.append(f"control study: {summary['control_note']}")
    if "paper" in summary:
        lines.append("with the paper comparison (lomp along the paper circle)")
    lines.append(
        f"wrote {out}/report.html, {out}/interactive.html, "
        f"{len(summary['figures'])} figures, tables and summary.json"
    )
    _emit(mode, summary, lines, "report summary")


@app.command()
def identify(
    trajectory: Path = typer.Option(
        ..., help=_TRAJ_HELP.replace(" (default: the model's built-in path)", "")
    ),
    measured: Path = typer.Option(..., help="CSV t [s], tau1..tauN [N]: measured actuator forces"),
    out: Path = typer.Option(..., help="output folder"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    wrench: list[float] = typer.Option(
        None,
        help="constant FX FY FZ MX MY MZ [N, N·m] (default: the model's load)",
        show_default=False,
    ),
    load: Path = typer.Option(None, help="CSV t,fx,fy,fz,mx,my,mz: time-varying wrench"),
    groups: str = typer.Option("type", help="coefficient groups: type, joint or all"),
    max_iter: int = typer.Option(
        20, help="most Gauss-Newton iterations on the loads (x50 evaluations for stribeck/lugre)"
    ),
    smooth: float = typer.Option(None, help=_SMOOTH_HELP),
    law: str = typer.Option(
        "coulomb_viscous",
        help="friction law fitted: coulomb_viscous (mu_c, mu_v), stribeck or lugre (mu_c, mu_s, "
        "v_s, mu_v; lugre keeps the model's sigma0, sigma1: not identifiable from forces)",
    ),
    v_r: float = typer.Option(
        None,
        help="sign of the fitted law as tanh(rate / V_R) [m/s or rad/s] (the simulated "
        "plant's 1e-3); default: the exact sign",
    ),
    as_json: bool = typer.Option(False, "--json", help=_JSON_HELP),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """Identify the joints' friction coefficients from measured actuator forces."""
    from .io import read_measured_forces
    from .io.outputs import output_folder
    from .studies.identify import GROUPINGS, ID_LAWS, run_identify

    mode = _mode(as_json, quiet)
    if groups not in GROUPINGS:
        raise PkmdynError(f"--groups: unknown '{groups}' (known: {', '.join(GROUPINGS)})")
    if law not in ID_LAWS:
        raise PkmdynError(f"--law: unknown '{law}' (known: {', '.join(ID_LAWS)})")
    if v_r is not None and not (math.isfinite(v_r) and v_r > 0):
        raise PkmdynError(f"--v-r must be finite and > 0 (m/s or rad/s), got {v_r}")
    if max_iter < 1:
        raise PkmdynError(f"--max-iter must be >= 1, got {max_iter}")
    m = _load(model)
    traj = _trajectory(m, trajectory, None, smooth)
    we = _wrench(m, traj, wrench, load)
    tau = read_measured_forces(measured, traj.t, len(m.actuators))
    info = _info(
        "identify", traj, model=model, measured=measured, groups=groups, smooth_hz=smooth,
        law=law, v_r=v_r,
    )  # fmt: skip
    with output_folder(out, info=info) as o:
        summary = run_identify(
            m, traj, tau, o.path, wrench_ext=we, groups=groups, max_iter=max_iter, law=law,
            v_r=v_r,
        )  # fmt: skip
    units = {"mu_c": "", "mu_s": "", "v_s": " m/s or rad/s", "mu_v": " N·s/m"}
    if mode != "human":
        return _emit(mode, summary, [], "identification summary")
    for name, g in summary["groups"].items():
        if g["mu_c"] is None:
            console.print(f"{name}: not identifiable ({g.get('reason', '')})", markup=False)
        else:
            parts = []
            for key, unit in units.items():
                if key in g:
                    std = g[f"{key}_std"]
                    err = f" ± {std:.2g}" if std is not None else " (undetermined)"
                    parts.append(f"{key} = {g[key]:.6g}{err}{unit}")
            console.print(f"{name}: " + ", ".join(parts), markup=False)
    cond = summary["condition"]  # None: nothing identifiable (infinite)
    console.print(
        f"residual RMS {summary['residual_rms_N']:.4g} N, "
        f"condition {'inf' if cond is None else format(cond, '.3g')}, "
        f"{summary['iterations']} iterations; wrote {out}/identification.json, identified.toml",
        markup=False,
    )


@app.command()
def design(
    trajectory: Path = typer.Option(None, help=_TRAJ_HELP),
    wrench: list[float] = typer.Option(
        None,
        help="constant FX FY FZ MX MY MZ [N, N·m] (default: the model's load)",
        show_default=False,
    ),
    load: Path = typer.Option(None, help="CSV t,fx,fy,fz,mx,my,mz: time-varying wrench"),
    out: Path = typer.Option(..., help="output folder"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    dt: float = typer.Option(None, help="sampling step of the built-in path [s]"),
    bins: int = typer.Option(20, help="bins of the load histograms"),
    smooth: float = typer.Option(None, help=_SMOOTH_HELP),
    as_json: bool = typer.Option(False, "--json", help="print design.json on stdout"),
    quiet: bool = typer.Option(False, "--quiet", "-q", help=_QUIET_HELP),
):
    """Drive sizing, joint loads, bearing life: design.json, tables and figures."""
    import json

    from .io.outputs import output_folder
    from .studies.design import run_design

    mode = _mode(as_json, quiet)
    if bins < 1:
        raise PkmdynError(f"--bins must be >= 1, got {bins}")
    m = _load(model)
    n = _check_dt(m, dt, trajectory)
    if n is not None:
        _check_memory(m, n)
    traj = _trajectory(m, trajectory, dt, smooth)
    _check_memory(m, traj.t.size)
    we = _wrench(m, traj, wrench, load)
    info = _info("design", traj, model=model, dt=dt, smooth_hz=smooth, load=load, bins=bins)
    with output_folder(out, info=info) as o:
        files = run_design(m, traj, we, o.path, bins=bins)
        design = json.loads(Path(files["design.json"]).read_text())
    line = f"wrote {', '.join(sorted(Path(f).name for f in files.values()))} to {out}"
    _emit(mode, design, [line], "design")


@app.command()
def sweep(
    spec: Path = typer.Argument(
        ..., help="sweep TOML file (model, trajectory, [grid] | [random] | [map])"
    ),
    out: Path = typer.Option(..., help="output folder (resumable: finished points are kept)"),
    scheduler: str = typer.Option(None, help="address of a running Dask scheduler"),
    workers: int = typer.Option(2, help="workers of the local Dask cluster"),
):
    """A sweep over model fields, speed and load, or a workspace map, on Dask (Parquet out)."""
    try:
        import distributed  # noqa: F401  (the optional extra pkmdyn[sweep])
    except ImportError:
        raise PkmdynError("pkmdyn sweep needs Dask: pip install 'pkmdyn[sweep]'") from None
    from .studies.sweep import run_sweep

    if workers < 1:
        raise PkmdynError(f"--workers must be >= 1, got {workers}")
    if not spec.is_file():
        raise PkmdynError(f"{spec}: no such sweep file")
    run = run_sweep(spec, out, scheduler=scheduler, n_workers=workers, progress=sys.stdout.isatty())
    console.print(
        f"{run.points} points: {run.computed} computed, {run.skipped} already done, "
        f"{run.failed} failed (see the status column) -> {out}/sweep.parquet",
        markup=False,
    )


@export_app.command("feedforward")
def export_feedforward(
    out: Path = typer.Option(..., help="output folder for <name>.csv and <name>.h"),
    rate: float = typer.Option(..., help="controller rate [Hz]"),
    model: str = typer.Option("lomp", help="preset name or TOML file"),
    trajectory: Path = typer.Option(None, help=_TRAJ_HELP),
    wrench: list[float] = typer.Option(
        None,
        help="constant FX FY FZ MX MY MZ [N, N·m] (default: the model's load)",
        show_default=False,
    ),
    load: Path = typer.Option(None, help="CSV t,fx,fy,fz,mx,my,mz: time-varying wrench"),
    friction: OnOff = typer.Option(OnOff.on, help="include the load-dependent friction"),
    dt: float = typer.Option(None, help="sampling step of the built-in path [s]"),
    name: str = typer.Option("feedforward", help="file stem"),
):
    """The feedforward actuator forces tau_ff(t) [N] at the controller rate, as CSV and C header."""
    from .dynamics import inverse_dynamics
    from .io.feedforward import write_feedforward
    from .io.outputs import output_folder

    _positive("--rate", rate)
    if not name.isidentifier():
        raise PkmdynError(f"--name must be a C identifier, got '{name}'")
    m = _load(model)
    traj = _trajectory(m, trajectory, dt)
    we = _wrench(m, traj, wrench, load)
    res = inverse_dynamics(
        m, traj.q, traj.qd, traj.qdd, wrench_ext=we, friction=friction == OnOff.on, t=traj.t
    )
    info = _info("export feedforward", traj, model=model, rate_hz=rate, friction=friction)
    with output_folder(out, info=info) as o:
        csv, h = write_feedforward(
            m,
            traj,
            res,
            o.path / f"{name}.csv",
            o.path / f"{name}.h",
            rate_hz=rate,
            prefix=f"pkmdyn_{name}",
        )
    console.print(f"wrote {out}/{csv.name} and {out}/{h.name} at {rate:g} Hz", markup=False)


@export_app.command("mjcf")
def export_mjcf(
    name: str = typer.Argument("lomp", help="preset name or TOML file"),
    output: Path = typer.Option(..., "-o", "--output", help="MJCF file to write"),
):
    """Write the model as MuJoCo XML (spanning tree + connect equality constraints)."""
    from .io.mjcf import mjcf_string
    from .io.outputs import atomic_write_text

    m = _load(name)
    atomic_write_text(output, mjcf_string(m))
    console.print(f"wrote {output}", markup=False)


@import_app.command("mjcf")
def import_mjcf_cmd(
    file: Path = typer.Argument(..., help="MuJoCo XML (MJCF) file"),
    output: Path = typer.Option(..., "-o", "--output", help="model TOML file to write"),
    friction: Path = typer.Option(
        None, help="friction overlay TOML: [all], [types.<type>], [joints.<name>] laws"
    ),
    key: str = typer.Option(None, help="keyframe (name or index) for the reference"),
    fix_base: bool = typer.Option(False, help="weld a free floating base to the world"),
    actuate: list[str] = typer.Option(
        None, help="make this hinge or slide a (zero-torque) actuated joint; repeatable"
    ),
    drop_couplings: bool = typer.Option(False, help="leave out joint equality constraints"),
    universal_hinge: list[str] = typer.Option(
        None,
        help="make this hinge of a planar loop closed by a connect a universal joint "
        "(releases the redundant out-of-plane direction); repeatable",
    ),
    spin_ball: list[str] = typer.Option(
        None,
        help="split this ball of a rod closed by a connect into a universal joint and a "
        "zero-torque revolute about the rod's line (its spin); repeatable",
    ),
    meshes: str = typer.Option(
        "auto", help="mesh geoms removed before compiling: auto (files absent), drop, keep"
    ),
    check: bool = typer.Option(True, help="refuse a machine that is not determinate"),
):
    """Import an MJCF closed-chain model as a pkmdyn model file (MuJoCo compiles it)."""
    from .io.mjcf_import import import_mjcf, to_toml
    from .io.outputs import atomic_write_text
    from .mechanisms import mechanism_for
    from .model import build_model

    imp = import_mjcf(
        file,
        key=key,
        fix_base=fix_base,
        actuate=tuple(actuate or ()),
        drop_couplings=drop_couplings,
        universal_hinges=tuple(universal_hinge or ()),
        spin_balls=tuple(spin_ball or ()),
        meshes=meshes,
        friction=friction,
        check=check,
    )
    if check:
        mechanism_for(build_model(imp.data, str(file)))
    atomic_write_text(output, to_toml(imp))
    console.print(escape(imp.report()), soft_wrap=True)
    console.print(f"wrote {output}", markup=False)


_MULTI = ("--kp", "--kv", "--wrench")


def _number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def expand_multi(argv: list[str]) -> list[str]:
    """``--kp 1 2 3`` -> ``--kp 1 --kp 2 --kp 3`` for the multi-value options (click takes a
    repeated option, not a variable number of values after one)."""
    out: list[str] = []
    i = 0
    while i < len(argv):
        a = argv[i]
        if a in _MULTI:
            j = i + 1
            while j < len(argv) and _number(argv[j]):
                out += [a, argv[j]]
                j += 1
            if j == i + 1:
                out.append(a)
            i = j
            continue
        out.append(a)
        i += 1
    return out


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def main() -> None:
    """Entry point: run the app, turning every error into one line ``error: ...`` on stderr.

    Exit status: 0 success, 2 bad input (a :class:`~pkmdyn.errors.PkmdynError`) or OS error
    (permission, not a directory, disk full, ...), 130 interrupted (Ctrl-C or SIGTERM; nothing
    written), 1 an internal error: any other exception, a bug to report (set PKMDYN_DEBUG=1 for
    its traceback).
    """
    from typer._click.exceptions import ClickException, NoArgsIsHelpError

    from .io.outputs import Interrupted, _os_message, catch_interrupts

    err = Console(stderr=True, highlight=False)

    def fail(msg: str, code: int):
        err.print(f"error: {escape(_one_line(msg))}", soft_wrap=True)
        sys.exit(code)

    try:
        catch_interrupts()
    except (ValueError, OSError):
        pass
    try:
        rv = app(args=expand_multi(sys.argv[1:]), prog_name="pkmdyn", standalone_mode=False)
    except Interrupted as exc:
        fail(str(exc), 130)
    except NoArgsIsHelpError as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except ClickException as exc:
        ctx = getattr(exc, "ctx", None)
        hint = f" (see '{ctx.command_path} --help')" if ctx is not None else ""
        fail(exc.format_message() + hint, 2)
    except (KeyboardInterrupt, EOFError):
        fail("interrupted: nothing written", 130)
    except PkmdynError as exc:  # every user mistake (InputError, ModelError, ...); a plain
        fail(str(exc), 2)  # ValueError is a bug and falls through to the internal error
    except MemoryError:
        fail("out of memory: use a larger --dt or a shorter trajectory", 2)
    except OSError as exc:
        fail(_os_message(exc), 2)
    except Exception as exc:
        if os.environ.get("PKMDYN_DEBUG"):
            raise
        fail(
            f"internal error: {type(exc).__name__}: {exc} (a bug in pkmdyn: please report it "
            "with the command; PKMDYN_DEBUG=1 shows the traceback)",
            1,
        )
    if rv == 130:
        fail("interrupted: nothing written", 130)
    sys.exit(rv if isinstance(rv, int) else 0)


if __name__ == "__main__":
    main()
