"""Studies behind the CLI commands: kinematics, dynamics, control and the paper's whole study.

Each ``run_*`` function computes with the public API, writes its files into a folder and returns
a JSON-ready summary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .dynamics import inverse_dynamics
from .errors import InputError
from .io import write_table
from .kinematics import mechanism_for
from .report import plot_drive_forces, plot_kinematics, plot_reactions
from .tables import dynamics_table, kinematics_table, zero_crossings

__all__ = [
    "control_cases",
    "dynamics_summary",
    "run_control",
    "run_dynamics",
    "run_kinematics",
    "run_paper",
]

DRIVE_JOINTS = ("U1", "U2", "U3", "P1", "P2", "P3", "S1", "S2", "S3")
CONSTRAINED_JOINTS = ("U4", "P4", "W4")


def run_kinematics(model, traj, out) -> dict:
    """Write kinematics.csv, its column guide and kinematics.png; return files and reversals."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    kin = mechanism_for(model).inverse(traj.q, traj.qd, traj.qdd)
    cols, guide = kinematics_table(traj, kin)
    csv_path = out / "kinematics.csv"
    write_table(csv_path, cols, guide)
    png = plot_kinematics(traj.t, kin, out / "kinematics.png")
    rev = [zero_crossings(traj.t, kin.ld[:, i]).tolist() for i in range(3)]
    return {"csv": str(csv_path), "png": str(png), "reversals": rev, "kinematics": kin}


def _force_mag(res, joints):
    idx = [res.joints.index(j) for j in joints]
    return np.linalg.norm(res.wrench[:, idx, :3], axis=2)


def _moment_mag(res, joints):
    idx = [res.joints.index(j) for j in joints]
    return np.linalg.norm(res.wrench[:, idx, 3:], axis=2)


def dynamics_summary(t, first, final, reversals) -> dict:
    """Maximum reactions, their increase due to friction, iterations, drive-force peaks.

    "Increase" is the largest pointwise increase over the samples and joints of the group
    (|F| converged - |F| iteration 1); "peak increase" compares the two maxima over time.
    """
    out: dict = {}
    inc, peak, mx = {}, {}, {}
    for group, joints in (("drive_limbs", DRIVE_JOINTS), ("constrained_limb", CONSTRAINED_JOINTS)):
        f0, f1 = _force_mag(first, joints), _force_mag(final, joints)
        inc[group] = float((f1 - f0).max())
        peak[group] = float(f1.max() - f0.max())
        mx[group] = {
            "frictionless": float(f0.max()),
            "friction": float(f1.max()),
            "joint": joints[int(np.argmax(f1.max(axis=0)))],
        }
    m0, m1 = _moment_mag(first, CONSTRAINED_JOINTS), _moment_mag(final, CONSTRAINED_JOINTS)
    out["iterations"] = int(final.iterations.max())
    out["iterations_engineering_1N"] = int(final.iterations_engineering.max())
    out["max_reaction_N"] = mx
    out["max_reaction_increase_N"] = inc
    out["peak_reaction_increase_N"] = peak
    out["max_torque_increase_Nm"] = {"constrained_limb": float((m1 - m0).max())}
    out["max_torque_Nm"] = {
        "constrained_limb": {"frictionless": float(m0.max()), "friction": float(m1.max())}
    }
    out["max_drive_force_N"] = {
        "frictionless": float(np.abs(first.tau).max()),
        "friction": float(np.abs(final.tau).max()),
    }
    peaks = []
    for i in range(final.tau.shape[1]):
        k = int(np.argmax(np.abs(final.tau[:, i])))
        peaks.append(
            {"actuator": final.actuators[i], "tau_N": float(final.tau[k, i]), "t_s": float(t[k])}
        )
    out["drive_force_peaks"] = peaks
    out["reversal_times_s"] = reversals
    act = [final.joints.index(a) for a in final.actuators]
    out["max_actuator_friction_N"] = float(np.linalg.norm(final.friction[:, act, :3], axis=2).max())
    out["friction_energy_J"] = float(-np.trapezoid(final.friction_power.sum(axis=1), t))
    return out


def run_dynamics(model, traj, wrench_ext, out, *, friction: bool = True, console=None) -> dict:
    """Inverse dynamics with (and without) friction; dynamics*.csv, Figs. 12-14 and a summary."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mech = mechanism_for(model)
    kin = mech.inverse(traj.q, traj.qd, traj.qdd)
    res = inverse_dynamics(
        model,
        traj.q,
        traj.qd,
        traj.qdd,
        wrench_ext=wrench_ext,
        friction=friction,
        keep_history=True,
        t=traj.t,
    )
    first = inverse_dynamics(
        model, traj.q, traj.qd, traj.qdd, wrench_ext=wrench_ext, friction=False, t=traj.t
    )
    cols, guide = dynamics_table(traj.t, res)
    write_table(out / "dynamics.csv", cols, guide)
    if friction:
        cols, guide = dynamics_table(traj.t, first)
        write_table(out / "dynamics_frictionless.csv", cols, guide)
    rev = [zero_crossings(traj.t, kin.ld[:, i]).tolist() for i in range(3)]
    plot_reactions(
        traj.t,
        first,
        res,
        ("U1", "U2", "U3"),
        out / "fig12_drive_limb_reactions.png",
        title="Driving-limb U-joint reactions (cf. paper Fig. 12)",
    )
    plot_reactions(
        traj.t,
        first,
        res,
        ("U4",),
        out / "fig13a_constrained_limb_reactions.png",
        title="Constrained-limb U4 reaction (cf. paper Fig. 13a)",
    )
    plot_reactions(
        traj.t,
        first,
        res,
        ("W4",),
        out / "fig13b_constrained_limb_torques.png",
        kind="moment",
        title="Constrained-limb torques at W4 (cf. paper Fig. 13b)",
    )
    plot_drive_forces(traj.t, first, res, out / "fig14_drive_forces.png", reversals=rev)
    summary = dynamics_summary(traj.t, first, res, rev)
    summary["friction"] = friction
    summary["samples"] = int(traj.t.size)
    return summary


PAPER_CONTROL = {
    "x": {"uncompensated": 0.295, "compensated": 0.134},
    "y": {"uncompensated": 0.286, "compensated": 0.128},
}


def _progress_bar(console, total, description):
    """A rich progress bar (or a no-op without a console) -> (update callable, context)."""
    from contextlib import nullcontext

    if console is None:
        return (lambda k, K: None), nullcontext()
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
    return (lambda k, K: prog.update(task, completed=k)), prog


def control_cases(compensation: str) -> tuple[str, ...]:
    """Controller names compared for ``--compensation none|model|both``."""
    return {
        "none": ("feedforward_pd",),
        "model": ("feedforward_pd_friction",),
        "both": ("pd", "feedforward_pd", "feedforward_pd_friction"),
    }[compensation]


def run_control(
    model,
    traj,
    out,
    *,
    compensation="both",
    kp=None,
    kv=None,
    wrench_ext=None,
    noise=0.0,
    quantisation=0.0,
    seed=0,
    method="verlet",
    dt_plant=1e-4,
    console=None,
) -> dict:
    """Closed-loop study: control.csv (+ guide), Figs. 16-17 and the error table."""
    from .control import PAPER_GAINS, Gains, make_controller, paper_plant, simulate
    from .report import plot_control

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    gains = PAPER_GAINS
    if kp or kv:
        for name, v in (("--kp", kp), ("--kv", kv)):
            if v and len(v) != 3:
                raise InputError(f"{name} takes 3 values (alpha, beta, l4), got {len(v)}")
        gains = Gains(kp=tuple(kp or PAPER_GAINS.kp), kv=tuple(kv or PAPER_GAINS.kv))
    if wrench_ext is None:
        wrench_ext = np.r_[model.load_force, model.load_moment]
    names = control_cases(compensation)
    ctrls = [make_controller(n, model, traj, gains=gains, wrench_ext=wrench_ext) for n in names]
    plant = paper_plant(model, noise=noise, quantisation=quantisation, seed=seed)
    update, ctx = _progress_bar(console, traj.t.size, "simulating the closed loop")
    with ctx:
        sim = simulate(
            plant,
            ctrls,
            traj,
            wrench_ext=wrench_ext,
            method=method,
            dt_plant=dt_plant,
            progress=update,
        )
    cols = {"t": sim.t}
    guide = {"t": ("s", "time (control instants, zero-order hold)")}
    for c, (n, u) in enumerate((("alpha", "rad"), ("beta", "rad"), ("l4", "m"))):
        cols[f"{n}_d"] = sim.q_d[:, c]
        guide[f"{n}_d"] = (u, f"desired {n}")
    for i, name in enumerate(sim.names):
        for c, (n, u) in enumerate((("alpha", "rad"), ("beta", "rad"), ("l4", "m"))):
            cols[f"{name}_{n}"] = sim.q[i, :, c]
            guide[f"{name}_{n}"] = (u, f"simulated {n} under {name}")
        for c, n in enumerate(("alpha", "beta")):
            cols[f"{name}_err_{n}_deg"] = np.rad2deg(sim.error[i, :, c])
            guide[f"{name}_err_{n}_deg"] = ("deg", f"{n} - {n}_d under {name}")
        for a in range(3):
            cols[f"{name}_tau{a + 1}"] = sim.tau[i, :, a]
            guide[f"{name}_tau{a + 1}"] = ("N", f"commanded actuator force {a + 1} under {name}")
    write_table(out / "control.csv", cols, guide)
    qd_deg = np.rad2deg(sim.q_d[:, :2])
    # the figures compare the paper's two cases (plain PD, far off, stays in the CSV and table)
    shown = [n for n in sim.names if n != "pd"] or list(sim.names)
    cases = {n: np.rad2deg(sim.q[sim.names.index(n), :, :2]) for n in shown}
    plot_control(sim.t, qd_deg, cases, out / "fig16_rotation_angles.png", error=False)
    plot_control(sim.t, qd_deg, cases, out / "fig17_rotation_errors.png", error=True)
    metrics = sim.metrics()
    table: dict = {
        "cases": metrics,
        "method": sim.method,
        "dt_plant_s": sim.dt_plant,
        "gains": {"kp": list(gains.kp), "kv": list(gains.kv)},
        "plant": {
            "mu_c_scale": 1.1,
            "stribeck_ratio": 1.3,
            "v_s": 0.005,
            "v_r": 1e-3,
            "noise": noise,
            "quantisation": quantisation,
            "seed": seed,
        },
    }
    if "feedforward_pd" in metrics and "feedforward_pd_friction" in metrics:
        un, co = metrics["feedforward_pd"], metrics["feedforward_pd_friction"]
        table["max_error_deg"] = {
            ax: {"uncompensated": un["max_error_deg"][ax], "compensated": co["max_error_deg"][ax]}
            for ax in ("x", "y")
        }
        table["reduction_percent"] = {
            ax: 100.0 * (1 - co["max_error_deg"][ax] / un["max_error_deg"][ax]) for ax in ("x", "y")
        }
        table["paper"] = {
            "max_error_deg": PAPER_CONTROL,
            "reduction_percent": {
                ax: 100.0 * (1 - v["compensated"] / v["uncompensated"])
                for ax, v in PAPER_CONTROL.items()
            },
        }
    if console is not None:
        _print_control_table(console, table)
    return table


def _print_control_table(console, table):
    from rich.table import Table

    tb = Table(title="tracking error of the platform rotations [deg]")
    for c in ("controller", "max X", "RMS X", "max Y", "RMS Y"):
        tb.add_column(c)
    for name, m in table["cases"].items():
        tb.add_row(
            name,
            f"{m['max_error_deg']['x']:.4f}",
            f"{m['rms_error_deg']['x']:.4f}",
            f"{m['max_error_deg']['y']:.4f}",
            f"{m['rms_error_deg']['y']:.4f}",
        )
    if "paper" in table:
        p = table["paper"]["max_error_deg"]
        tb.add_row(
            "paper, measured: uncompensated",
            f"{p['x']['uncompensated']:.3f}",
            "",
            f"{p['y']['uncompensated']:.3f}",
            "",
        )
        tb.add_row(
            "paper, measured: compensated",
            f"{p['x']['compensated']:.3f}",
            "",
            f"{p['y']['compensated']:.3f}",
            "",
        )
        r, pr = table["reduction_percent"], table["paper"]["reduction_percent"]
        tb.add_row(
            "reduction (max) %",
            f"{r['x']:.1f} (paper {pr['x']:.1f})",
            "",
            f"{r['y']:.1f} (paper {pr['y']:.1f})",
            "",
        )
    console.print(tb)


PAPER_VALUES = {
    "dynamics": {
        "iterations": 3,
        "max_reaction_increase_N": {"drive_limbs": 350.0, "constrained_limb": 560.0},
        "max_torque_increase_Nm": {"constrained_limb": 108.0},
        "max_drive_force_N": {"frictionless": None, "friction": None},
        "reversal_times_s": [0.28, 0.45, 0.62, 0.95],
    },
    "control": {
        "max_error_deg": PAPER_CONTROL,
        "reduction_percent": {
            ax: 100.0 * (1 - v["compensated"] / v["uncompensated"])
            for ax, v in PAPER_CONTROL.items()
        },
    },
}

REASONS = {
    "iterations": "The paper stops at an engineering tolerance; pkmdyn reports the solve count to "
    "a 1 N change (engineering, comparable) and to round-off (1e-9 N + 1e-12 ‖tau‖).",
    "drive_limbs": "In pkmdyn U and S friction are moments, and the ball-screw (P-joint) friction "
    "force is an action-reaction pair between housing and rod: it raises the actuator force, "
    "not the force the rod passes on (SPEC §4), so the joint forces change only through the "
    "friction moments. Here the ball-screw friction force itself peaks at {screw_N:.0f} N, "
    "the size of the paper's 350 N: the paper's lumped-limb balance (eq. 22) adds it as an "
    "external force on the limb. Mass distribution and inertia (the paper's J = m l^2/3) "
    "also differ.",
    "constrained_limb": "On the paper circle ‖p‖ is constant, so the central guide P4 never "
    "slides and has no Coulomb friction (sgn(0) = 0, SPEC §4); the paper's "
    "guide moment f r4 is not applied. Only U4 friction moments remain.",
    "torque": "As above: no P4 sliding friction and no f r4 guide moment; the W4 moments change "
    "only through the U4 and S friction moments.",
    "drive_force": "The paper does not give these peaks; SPEC §3 expects 3.3-4.2 kN "
    "frictionless. With friction the ball-screw Coulomb term (0.12 ‖F‖) adds "
    "a step of about 2 x 0.12 ‖F‖ at each limb-velocity reversal.",
    "reversals": "The force steps fall at each limb's velocity reversal; with this geometry and "
    "the 1 Hz circle they are 1/3 period apart per limb (SPEC §6 expects them "
    "elsewhere than the paper's 0.28, 0.45, 0.62, 0.95 s, which the paper ties to a "
    "'helical' path it does not specify).",
    "control": "pkmdyn simulates the robot with the only model error being friction (mu_c +10 %, "
    "a Stribeck rise to 1.3x, SPEC §5), so the model-based feedforward removes most "
    "of the friction error. The paper measured a real robot, whose remaining error "
    "comes from effects outside the model (flexibility, servo dynamics, backlash).",
}


def _flat_reversals(rev):
    return sorted(round(x, 4) for r in rev for x in r)


def run_paper(
    model,
    out,
    *,
    dt: float = 1e-3,
    control_duration: float | None = None,
    method: str = "verlet",
    console=None,
) -> dict:
    """The paper's whole study into ``out``: figures, CSV, summary.json, report.md/.html."""
    import json

    from .report import plot_robot, write_html
    from .trajectories import paper_circle

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    say = console.print if console is not None else (lambda *a, **k: None)
    traj = paper_circle(model, dt=dt)
    wrench = np.r_[model.load_force, model.load_moment]
    say(f"[1/4] kinematics of the paper circle ({traj.t.size} samples, dt = {dt:g} s)")
    kin_out = run_kinematics(model, traj, out)
    kin = kin_out["kinematics"]
    say("[2/4] inverse dynamics, frictionless and friction-converged")
    dyn = run_dynamics(model, traj, wrench, out, friction=True)
    say("[3/4] closed-loop control study (plant at 10 kHz, controller at 1 kHz)")
    ctrl_traj = paper_circle(model, dt=1e-3)
    if control_duration is not None:
        ctrl_traj = ctrl_traj.until(control_duration)
    ctrl = run_control(
        model,
        ctrl_traj,
        out,
        compensation="both",
        wrench_ext=wrench,
        method=method,
        console=console,
    )
    say("[4/4] robot picture, summary and report")
    k_pose = int(np.argmin(np.abs(traj.t - 0.25)))
    plot_robot(
        model,
        kin,
        k_pose,
        out / "robot.png",
        title=f"LOMP robot on the paper circle, t = {traj.t[k_pose]:.3f} s",
    )
    summary = {
        "schema": "pkmdyn.paper_summary/1",
        "model": model.name,
        "trajectory": traj.params,
        "load": {
            "force_N": list(map(float, model.load_force)),
            "moment_Nm": list(map(float, model.load_moment)),
        },
        "dynamics": {
            "iterations": dyn["iterations"],
            "iterations_engineering_1N": dyn["iterations_engineering_1N"],
            "max_reaction_increase_N": dyn["max_reaction_increase_N"],
            "peak_reaction_increase_N": dyn["peak_reaction_increase_N"],
            "max_torque_increase_Nm": dyn["max_torque_increase_Nm"],
            "max_reaction_N": dyn["max_reaction_N"],
            "max_drive_force_N": dyn["max_drive_force_N"],
            "drive_force_peaks": dyn["drive_force_peaks"],
            "reversal_times_s": _flat_reversals(dyn["reversal_times_s"]),
            "reversal_times_by_limb_s": dyn["reversal_times_s"],
            "friction_energy_J": dyn["friction_energy_J"],
            "max_actuator_friction_N": dyn["max_actuator_friction_N"],
        },
        "control": {
            "max_error_deg": ctrl["max_error_deg"],
            "reduction_percent": ctrl["reduction_percent"],
            "cases": ctrl["cases"],
            "method": ctrl["method"],
            "dt_plant_s": ctrl["dt_plant_s"],
            "duration_s": float(ctrl_traj.t[-1]),
            "gains": ctrl["gains"],
            "plant": ctrl["plant"],
        },
        "paper": PAPER_VALUES,
        "assumptions": list(model.assumptions),
    }
    summary["comparison"] = _comparison(summary)
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    md = _report_md(model, summary)
    (out / "report.md").write_text(md)
    write_html(md, out, out / "report.html", "pkmdyn: the LOMP paper study")
    return summary


def _comparison(s) -> list[dict]:
    d, c, p = s["dynamics"], s["control"], s["paper"]

    def row(claim, paper, ours, unit, reason):
        return {
            "claim": claim,
            "paper": paper,
            "pkmdyn": ours,
            "unit": unit,
            "reason": REASONS[reason].format(screw_N=d["max_actuator_friction_N"]),
        }

    return [
        row(
            "friction iteration converges at",
            p["dynamics"]["iterations"],
            f"{d['iterations_engineering_1N']} (1 N) / {d['iterations']} (round-off)",
            "solves",
            "iterations",
        ),
        row(
            "max drive-limb reaction increase",
            350.0,
            round(d["max_reaction_increase_N"]["drive_limbs"], 1),
            "N",
            "drive_limbs",
        ),
        row(
            "max constrained-limb reaction increase",
            560.0,
            round(d["max_reaction_increase_N"]["constrained_limb"], 1),
            "N",
            "constrained_limb",
        ),
        row(
            "max constrained-limb torque increase",
            108.0,
            round(d["max_torque_increase_Nm"]["constrained_limb"], 1),
            "N·m",
            "torque",
        ),
        row(
            "max drive force, frictionless / friction",
            "not given",
            f"{d['max_drive_force_N']['frictionless']:.0f} / "
            f"{d['max_drive_force_N']['friction']:.0f}",
            "N",
            "drive_force",
        ),
        row(
            "drive-force steps at motion reversals",
            "0.28, 0.45, 0.62, 0.95",
            ", ".join(f"{x:.3f}" for x in d["reversal_times_s"]),
            "s",
            "reversals",
        ),
        row(
            "max error about X, uncompensated -> compensated",
            "0.295 -> 0.134",
            f"{c['max_error_deg']['x']['uncompensated']:.3f} -> "
            f"{c['max_error_deg']['x']['compensated']:.3f}",
            "deg",
            "control",
        ),
        row(
            "max error about Y, uncompensated -> compensated",
            "0.286 -> 0.128",
            f"{c['max_error_deg']['y']['uncompensated']:.3f} -> "
            f"{c['max_error_deg']['y']['compensated']:.3f}",
            "deg",
            "control",
        ),
        row(
            "error reduction X / Y",
            "54.6 / 55.2",
            f"{c['reduction_percent']['x']:.1f} / {c['reduction_percent']['y']:.1f}",
            "%",
            "control",
        ),
    ]


def _report_md(model, s) -> str:
    d, c = s["dynamics"], s["control"]
    lines = [
        "# pkmdyn: the LOMP paper study",
        "",
        "Liu, Jin, Yin, Lubricants 2025, 13, 504: dynamics of the 3-UPS/UP large-optical-mirror "
        "processing robot with load-dependent joint friction, and feedforward-PD friction "
        "compensation. Rerun by `pkmdyn paper` on the built-in preset "
        f"`{model.name}`. SI units throughout.",
        "",
        "## Paper vs pkmdyn",
        "",
        "| claim | paper | pkmdyn | unit | reason for the difference |",
        "|---|---|---|---|---|",
    ]
    for r in s["comparison"]:
        lines.append(
            f"| {r['claim']} | {r['paper']} | {r['pkmdyn']} | {r['unit']} | {r['reason']} |"
        )
    lines += [
        "",
        "## Load case and trajectory",
        "",
        "- Platform centre on the circle x = cx + r cos(2 pi t / T), y = cy + r sin(2 pi t / T), "
        f"z = cz with (cx, cy, cz) = {s['trajectory']['centre_m']} m, "
        f"r = {s['trajectory']['radius_m']:g} m, T = {s['trajectory']['period_s']:g} s, over "
        f"{s['trajectory']['duration_s']:g} s sampled every {s['trajectory']['dt_s']:g} s "
        "(exact derivatives).",
        f"- Constant external wrench at o: F = {s['load']['force_N']} N, "
        f"M = {s['load']['moment_Nm']} N·m (base frame).",
        f"- Friction dissipated over the circle: {d['friction_energy_J']:.1f} J.",
        "",
        "## Figures",
        "",
        "![Driving-limb U-joint reactions, iteration 1 vs converged (cf. Fig. 12)]"
        "(fig12_drive_limb_reactions.png)",
        "",
        "![Constrained-limb U4 reaction (cf. Fig. 13a)](fig13a_constrained_limb_reactions.png)",
        "",
        "![Constrained-limb torques at W4 (cf. Fig. 13b)](fig13b_constrained_limb_torques.png)",
        "",
        "![Driving forces, iteration 1 vs converged (cf. Fig. 14)](fig14_drive_forces.png)",
        "",
        "![Platform rotations about X and Y (cf. Fig. 16)](fig16_rotation_angles.png)",
        "",
        "![Rotation errors about X and Y (cf. Fig. 17)](fig17_rotation_errors.png)",
        "",
        "![The robot at t = 0.25 s](robot.png)",
        "",
        "![Limb lengths and extension rates](kinematics.png)",
        "",
        "## Control study",
        "",
        f"Plant: the same bodies, friction mu_c x1.1 with a Stribeck rise to 1.3x "
        f"(v_s = 0.005), tanh(v/1e-3) sign; integrated by {c['method']} at "
        f"{1 / c['dt_plant_s']:.0f} Hz; controllers at 1 kHz with zero-order hold over "
        f"{c['duration_s']:.3f} s; gains Kp = {c['gains']['kp']}, Kv = {c['gains']['kv']}.",
        "",
        "| controller | max X [deg] | RMS X [deg] | max Y [deg] | RMS Y [deg] |",
        "|---|---|---|---|---|",
    ]
    for name, m in c["cases"].items():
        lines.append(
            f"| {name} | {m['max_error_deg']['x']:.4f} | {m['rms_error_deg']['x']:.4f}"
            f" | {m['max_error_deg']['y']:.4f} | {m['rms_error_deg']['y']:.4f} |"
        )
    lines += ["", "## Model assumptions (not in the paper, SPEC §3)", ""]
    lines += [f"- {a}" for a in s["assumptions"]]
    lines += [
        "",
        "## Files",
        "",
        "- kinematics.csv, dynamics.csv, dynamics_frictionless.csv, control.csv: every "
        "plotted series; each has a <name>.columns.csv guide (column, unit, description).",
        "- summary.json: the numbers above (layout pkmdyn.paper_summary/1, see README).",
        "",
    ]
    return "\n".join(lines)
