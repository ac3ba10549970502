"""Forward dynamics and closed-loop simulation, numpy vs compiled (numba) backend:
`python bench/bench_simulate.py [--quick]`.

* ``fd_single_pose_us``: one friction-converged forward-dynamics call (plant laws, one pose,
  ``Solver.forward``) [µs], numpy and numba.
* ``simulate_realtime_factor``: the paper's closed loop (paper circle, or the machine's default
  path where it has none; 1 s, plant 10 kHz velocity Verlet, controller 1 kHz, the three
  controllers at once) — simulated seconds per wall second (> 1: faster than real time), numpy
  (``sim.simulate``) and numba (``simulate_compiled``).

Merges these two keys per preset into bench/out/bench.json (read, update, write). Presets
without compiled kinematics (``KINEMATICS``) get the single-pose numbers only. Wall time on
this machine, best of a few runs.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import pkmdyn
from pkmdyn import sim
from pkmdyn.dynamics import Solver
from pkmdyn.dynamics.solver import KINEMATICS
from pkmdyn.model import preset_names
from pkmdyn.sim.compiled import simulate_compiled

OUT = Path(__file__).resolve().parent / "out" / "bench.json"
TARGET_US, TARGET_RTF = 20.0, 10.0
PAPER_CONTROLLERS = ("pd", "feedforward_pd", "feedforward_pd_friction")


def best(f, repeat=3):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def fd_single(model, quick: bool) -> dict:
    tr = pkmdyn.default_path(model)
    we = model.wrench_ext
    laws = sim.true_friction_plant(model).laws
    ref = Solver(model, "numpy", laws=laws)
    fast = Solver(model, "numba", laws=laws)
    k = tr.q.shape[0] // 3
    q, qd = tr.q[k].copy(), tr.qd[k].copy()
    tau = fast.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we)
    out = np.empty(q.shape)
    fast.forward(q, qd, tau, we, out=out)  # load / compile
    n = 200 if quick else 2000

    def loop_fast():
        for _ in range(n):
            fast.forward(q, qd, tau, we, out=out)

    def loop_ref():
        for _ in range(20):
            ref.forward(q, qd, tau, we)

    return {
        "numpy": best(loop_ref) / 20 * 1e6,
        "numba": best(loop_fast) / n * 1e6,
    }


def paper_loop(model, duration: float):
    """The paper's closed loop on ``model`` for ``duration`` [s]: the paper circle (or the
    machine's default path where it has none) at 1 kHz, the three controllers with the model's
    gains, the true-friction plant, 10 kHz velocity Verlet. Returns (tr, controllers, plant,
    simulate keywords); also bench_mujoco's closed loop."""
    try:
        tr = pkmdyn.paper_circle(model, duration=duration, dt=1e-3)
    except pkmdyn.PkmdynError:  # a machine without the paper circle: its default path
        tr = pkmdyn.default_path(model, dt=1e-3).until(duration)
    we = model.wrench_ext
    gains = sim.Gains.from_model(model)
    ctrls = [
        sim.make_controller(n, model, tr, gains=gains, wrench_ext=we) for n in PAPER_CONTROLLERS
    ]
    kw = {"wrench_ext": we, "dt_plant": 1e-4, "method": "verlet"}
    return tr, ctrls, sim.true_friction_plant(model), kw


def realtime(model, quick: bool) -> dict:
    duration = 0.2 if quick else 1.0
    tr, ctrls, plant, kw = paper_loop(model, duration)
    we, gains = model.wrench_ext, ctrls[0].gains
    simulate_compiled(plant, ctrls, tr, **kw)  # load the compiled loop (disk cache)
    t_fast = best(lambda: simulate_compiled(plant, ctrls, tr, **kw), 3)
    tr_np = tr if not quick else tr.until(0.05)
    ctrls_np = ctrls
    if quick:  # the controllers are sampled on the trajectory they follow
        ctrls_np = [
            sim.make_controller(n, model, tr_np, gains=gains, wrench_ext=we)
            for n in PAPER_CONTROLLERS
        ]
    t0 = time.perf_counter()
    ref = sim.simulate(plant, ctrls_np, tr_np, **kw)
    t_np = time.perf_counter() - t0
    got = simulate_compiled(plant, ctrls_np, tr_np, **kw)
    diff = max(
        float(np.abs(getattr(got, f) - getattr(ref, f)).max() / np.abs(getattr(ref, f)).max())
        for f in ("q", "qd", "tau")
    )
    return {
        "numpy": float(tr_np.duration / t_np),
        "numba": float(duration / t_fast),
        "numba_wall_s": float(t_fast),
        "duration_s": duration,
        "controllers": len(ctrls),
        "plant_hz": 1e4,
        "control_hz": 1e3,
        "max_rel_diff_vs_numpy": diff,
    }


def main(argv: list[str]) -> None:
    quick = "--quick" in argv
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    print(f"{'preset':8} {'fd 1 pose numpy':>16} {'numba':>9} {'sim RTF numpy':>14} {'numba':>8}")
    for name in preset_names():
        model = pkmdyn.load_model(name)
        entry = data.setdefault(name, {})
        try:
            fd = fd_single(model, quick)
        except Exception as exc:  # a preset the compiled path does not serve
            print(f"{name:8} forward dynamics skipped: {exc}")
            continue
        entry["fd_single_pose_us"] = fd
        rtf = None
        if model.mechanism in KINEMATICS:
            rtf = realtime(model, quick)
        entry["simulate_realtime_factor"] = rtf
        r_np = f"{rtf['numpy']:14.3f} {rtf['numba']:8.2f}" if rtf else f"{'-':>14} {'-':>8}"
        print(f"{name:8} {fd['numpy']:14.0f}µs {fd['numba']:7.1f}µs {r_np}")
        if rtf:
            print(
                f"         closed loop: {rtf['duration_s']} s in {rtf['numba_wall_s']:.3f} s "
                f"(target RTF >= {TARGET_RTF:g}), max rel diff vs numpy "
                f"{rtf['max_rel_diff_vs_numpy']:.1e}; fd target <= {TARGET_US:g} µs"
            )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(sys.argv[1:])
