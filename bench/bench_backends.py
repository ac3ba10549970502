"""numpy vs compiled (numba) backend, per preset: run with `make bench` or
`python bench/bench_backends.py [--quick]`.

Friction-converged and frictionless inverse dynamics, kinematics included, batched (all
reactions and tau only) and for one pose; bytes kept per sample. Writes bench/out/bench.json
with, per preset, id_friction_samples_per_s, id_frictionless_samples_per_s, id_single_pose_us,
fd_single_pose_us and simulate_realtime_factor (added by bench_simulate.py, run after this),
bytes_per_sample. Wall time on this machine; best of a few runs.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

import pkmdyn
from pkmdyn.dynamics import Solver
from pkmdyn.model import preset_names

OUT = Path(__file__).resolve().parent / "out" / "bench.json"
TARGET_SPS, TARGET_US = 1e6, 20.0


def best(f, repeat=5):
    t = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        f()
        t.append(time.perf_counter() - t0)
    return min(t)


def per_call_us(f, n):
    def loop():
        for _ in range(n):
            f()

    return best(loop, 3) / n * 1e6


def bench_preset(name: str, quick: bool) -> dict:
    model = pkmdyn.load_model(name)
    tr = pkmdyn.default_path(model)
    we = model.wrench_ext
    from pkmdyn.dynamics.solver import KINEMATICS

    compiled_kin = model.mechanism in KINEMATICS
    n_big = 20_000 if (quick or not compiled_kin) else 200_000
    reps = -(-n_big // tr.q.shape[0])
    q, qd, qdd = (np.tile(x, (reps, 1))[:n_big] for x in (tr.q, tr.qd, tr.qdd))
    n_np = min(2000, tr.q.shape[0])
    ref = Solver(model, "numpy")
    t0 = time.perf_counter()
    fast = Solver(model, "numba")
    fast.inverse(q[:8], qd[:8], qdd[:8], we, outputs="all")
    fast.inverse(q[0], qd[0], qdd[0], we, outputs="all")
    first_call_s = time.perf_counter() - t0
    out = {"first_call_s": first_call_s, "samples": n_big}
    for key, fr in (("id_friction_samples_per_s", True), ("id_frictionless_samples_per_s", False)):
        row = {}
        row["numpy_all"] = n_np / best(
            lambda fr=fr: ref.inverse(tr.q[:n_np], tr.qd[:n_np], tr.qdd[:n_np], we, friction=fr),
            3,
        )
        for outputs in ("all", "tau"):
            row[f"numba_{outputs}"] = n_big / best(
                lambda fr=fr, o=outputs: fast.inverse(q, qd, qdd, we, friction=fr, outputs=o)
            )
        out[key] = row
    k = tr.q.shape[0] // 3
    out["id_single_pose_us"] = {
        "numpy": per_call_us(lambda: ref.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we), 50),
        "numba": per_call_us(lambda: fast.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we), 5000),
        "numba_all": per_call_us(
            lambda: fast.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we, outputs="all"), 5000
        ),
        "numba_frictionless": per_call_us(
            lambda: fast.inverse(tr.q[k], tr.qd[k], tr.qdd[k], we, friction=False), 5000
        ),
    }
    na, nj, nq = fast.na, fast.nj, fast.nq
    out["bytes_per_sample"] = {
        "all": 8 * (na + 6 * nj) + 8 * 3,  # tau, wrenches, per-sample info (3 int64)
        "tau": 8 * na + 8 * 3,
        "inputs": 8 * 3 * nq,
    }
    out["compiled_kinematics"] = fast._kin is not None
    return out


def main() -> None:
    quick = "--quick" in sys.argv
    import numba

    print(
        f"numba {numba.__version__}, {numba.get_num_threads()} threads; targets: "
        f"{TARGET_SPS:.0e} samples/s friction-converged with all reactions, "
        f"{TARGET_US:g} us per pose"
    )
    results = {}
    for name in preset_names():
        try:
            results[name] = bench_preset(name, quick)
        except Exception as exc:  # a preset whose mechanism is missing here
            print(f"{name}: skipped ({type(exc).__name__}: {exc})")
            continue
        r = results[name]
        print(
            f"\n{name} ({'compiled' if r['compiled_kinematics'] else 'numpy'} kinematics; "
            f"first call incl. cache load {r['first_call_s']:.2f} s)"
        )
        for key in ("id_friction_samples_per_s", "id_frictionless_samples_per_s"):
            row = r[key]
            print(
                f"  {key:<31} numpy {row['numpy_all']:>10.0f}   numba all "
                f"{row['numba_all']:>10.0f} ({row['numba_all'] / row['numpy_all']:5.1f}x)   "
                f"tau only {row['numba_tau']:>10.0f}   "
                f"target {row['numba_all'] / TARGET_SPS:.2f} of 1e6"
            )
        sp = r["id_single_pose_us"]
        print(
            f"  single pose, friction [us]      numpy {sp['numpy']:8.1f}   numba "
            f"{sp['numba']:6.1f} ({sp['numpy'] / sp['numba']:.0f}x; all reactions "
            f"{sp['numba_all']:.1f}, frictionless {sp['numba_frictionless']:.1f}; "
            f"target {TARGET_US:g})"
        )
        b = r["bytes_per_sample"]
        print(f"  bytes per sample kept           all reactions {b['all']}, tau only {b['tau']}")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(results, indent=2))
    print(f"\nwrote {OUT}")


if __name__ == "__main__":
    main()
