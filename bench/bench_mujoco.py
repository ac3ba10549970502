"""pkmdyn beside MuJoCo, per preset, in one process: run with `make bench` or
`python bench/bench_mujoco.py [--quick]`.

Each preset's own MJCF export (`pkmdyn export mjcf`) is loaded in MuJoCo; MuJoCo is frictionless
and computes no loop reactions, so pkmdyn does more work. Measured in 7 rounds, each timing every
call in turn (times: the best round; ratios: the median over the rounds of the ratio within a
round, so that a burst of load on the machine hits both sides of it):

* ``mj_inverse_us``, ``mj_forward_us``: one call on the exported model at its keyframe.
* ``inverse_us``, ``forward_us``: pkmdyn's compiled backend, one pose per call, friction
  converged, every reaction (``Solver(model, "numba").inverse(..., outputs="all")``,
  ``.forward``), the calls stepping through 200 consecutive samples of the default path and
  back, as a servo loop would (a machine with loop-closure kinematics then takes its usual
  Newton steps from the previous sample's solution; one pose repeated takes none, and the
  generic machines' prepared inverse ran 10-22% faster that way, in one process, 2026-12-25).
* ``prepared_inverse_us``, ``prepared_forward_us``: the same through the prepared calls
  (``ws = s.workspace()`` once, then ``s.inverse_into(ws, ...)``, ``s.forward_into(ws, ...)``:
  no validation, no allocation), and their ratios ``ratio_prepared_inverse``,
  ``ratio_prepared_forward`` to mj_inverse, mj_forward; ``prepared_forward_warm_us`` and
  ``ratio_prepared_forward_warm``: ``forward_into`` on a ``workspace(warm_start=True)``, which
  starts each call's friction iteration from the last call's solution (as ``mj_forward`` starts
  from ``qacc_warmstart``; equal to the cold call to the friction tolerance).
* ``prepared_inverse_frictionless_us``, ``prepared_forward_frictionless_us`` and their
  ratios ``ratio_prepared_inverse_frictionless``, ``ratio_prepared_forward_frictionless``: the
  prepared calls on a ``workspace(friction=False, outputs="all")``, i.e. MuJoCo's own work
  (frictionless) plus pkmdyn's loop closure and every joint reaction, so that the table shows
  how much of the gap is the friction iteration; ``friction_solves``: the median solves per
  pose of the friction-converged prepared inverse and forward (``ws.info[0]``,
  ``ws.fd_info[0]``).
* ``batch_samples_per_s`` (friction converged, tau only, the default path repeated to about
  2 x 10^4 samples, on every thread) and ``batch_per_mj_inverse`` = samples per mj_inverse call
  time, in 7 rounds that each time mj_inverse (one thread) and then the batch: the best round's
  rate times the best mj_inverse time (the issue's figure, kept conservative because the two
  sides use different threads); ``batch_per_mj_inverse_rounds``, the median over the rounds of
  the ratio within each round, for comparison.
* ``closed_loop``: the paper's closed loop (1 s of the paper circle, or of the machine's default
  path where it has none; plant 10 kHz velocity Verlet, controller 1 kHz, the three controllers at
  once: 3 x 10^4 plant steps, ``simulate_compiled``, the plant's limit check included) beside
  as many MuJoCo ``mj_step`` calls (semi-implicit Euler, one evaluation per step like the
  plant's Verlet, run by ``mujoco.rollout`` in C), both on every thread (pkmdyn runs the
  controllers' loops in parallel, rollout one MjData per thread) and neither paying Python per
  step: wall time per plant step ``pkmdyn_us_per_step``, ``mj_step_us`` (best of 3 rounds
  that each run both) and their ``ratio`` (the median of the rounds'; the issue's target: <= 1).
* ``newton_steps``: Newton steps per pose of the generic loop closure along the default path,
  warm-started from the previous sample (median, max); None for a closed-form mechanism.
* ``ratio_inverse``, ``ratio_forward``: pkmdyn time / MuJoCo time (the issue's targets: <= 1).

Absolute times drift by several times between days on this machine; the ratios are the result.
Merges a ``mujoco`` key per preset into bench/out/bench.json.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np

import pkmdyn
from pkmdyn._jit import get_num_threads
from pkmdyn.dynamics import Solver
from pkmdyn.mechanisms import mechanism_for
from pkmdyn.model import preset_names

OUT = Path(__file__).resolve().parent / "out" / "bench.json"


def per_call_rounds(fs, n, rounds=7):
    """Per-call times [µs] of the functions ``fs``, (rounds, len(fs)): every round times each of
    them in turn (n calls), so that a burst of load on this shared machine hits both sides of a
    ratio taken within one round, in the reverse order every other round (in a fixed order the
    later of two identical calls measured up to 11% slower, 2026-12-25). An entry that is a
    list of m functions (one per sample) is called in the order 0, 1, ..., m - 1, m - 1, ...,
    0, 0, 1, ... (consecutive samples)."""
    seqs = [[f] * n if callable(f) else [f[_bounce(j, len(f))] for j in range(n)] for f in fs]
    t = np.empty((rounds, len(fs)))
    for r in range(rounds):
        order = range(len(seqs)) if r % 2 == 0 else range(len(seqs) - 1, -1, -1)
        for i in order:
            seq = seqs[i]
            t0 = time.perf_counter()
            for f in seq:
                f()
            t[r, i] = (time.perf_counter() - t0) / n * 1e6
    return t


def _bounce(j, m):
    """Index j of the sequence 0, 1, ..., m - 1, m - 1, ..., 0, 0, 1, ..."""
    j %= 2 * m
    return j if j < m else 2 * m - 1 - j


def closed_loop(model, mm, reps: int) -> dict:
    """The paper's closed loop (see the module docstring) beside as many Euler mj_steps, timed
    in ``reps`` interleaved rounds (times: the best round; ratio: the median of the rounds')."""
    import mujoco
    from mujoco import rollout

    from bench_simulate import paper_loop
    from pkmdyn.sim.compiled import simulate_compiled

    tr, ctrls, plant, kw = paper_loop(model, 1.0)
    steps = len(ctrls) * round(tr.duration / 1e-4)
    simulate_compiled(plant, ctrls, tr, **kw)  # load the compiled loop
    mm.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    mm.opt.timestep = 1e-4
    datas = [mujoco.MjData(mm) for _ in range(get_num_threads())]
    d = datas[0]
    if mm.nkey:
        mujoco.mj_resetDataKeyframe(mm, d, 0)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.zeros((len(ctrls), mujoco.mj_stateSize(mm, spec)))
    for row in state:
        mujoco.mj_getState(mm, d, row, spec)
    ctrl = np.zeros((len(ctrls), steps // len(ctrls), mm.nu))
    rollout.rollout(mm, datas, state, ctrl)
    t = np.empty((reps, 2))
    for r in range(reps):
        t0 = time.perf_counter()
        simulate_compiled(plant, ctrls, tr, **kw)
        t1 = time.perf_counter()
        rollout.rollout(mm, datas, state, ctrl)
        t[r] = t1 - t0, time.perf_counter() - t1
    t_pk, t_mj = t.min(axis=0)
    return {
        "duration_s": float(tr.duration),
        "plant_steps": steps,
        "pkmdyn_us_per_step": t_pk / steps * 1e6,
        "mj_step_us": t_mj / steps * 1e6,
        "ratio": float(np.median(t[:, 0] / t[:, 1])),
        "threads": get_num_threads(),
    }


def batch_rounds(s, tr, we, mm, d, n, rounds=7, samples=20000):
    """The friction-converged batch (tau only) of the default path repeated to about
    ``samples`` samples, each round timed after ``n`` mj_inverse calls: (samples/s of the best
    round, samples per mj_inverse time of the best rounds, the median over the rounds of
    samples per mj_inverse time within the round)."""
    import mujoco

    rep = max(1, samples // tr.t.size)
    q, qd, qdd = (np.ascontiguousarray(np.tile(x, (rep, 1))) for x in (tr.q, tr.qd, tr.qdd))
    s.inverse(q, qd, qdd, we)
    t = np.empty((rounds, 2))
    for r in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            mujoco.mj_inverse(mm, d)
        t1 = time.perf_counter()
        s.inverse(q, qd, qdd, we)
        t[r] = (t1 - t0) / n, time.perf_counter() - t1
    sps = q.shape[0] / t[:, 1]
    return float(sps.max()), float(sps.max() * t[:, 0].min()), float(np.median(sps * t[:, 0]))


def friction_solves(s, ws, Q, Qd, Qdd, Tau, wec):
    """Median solves per pose of the friction iteration, prepared inverse and forward, over
    the timed samples (``ws.info[0]``, ``ws.fd_info[0]``; 1 = the frictionless solve alone)."""
    inv, fwd = [], []
    for i in range(len(Q)):
        s.inverse_into(ws, Q[i], Qd[i], Qdd[i], wec)
        inv.append(int(ws.info[0]))
        s.forward_into(ws, Q[i], Qd[i], Tau[i], wec)
        fwd.append(int(ws.fd_info[0]))
    return {"inverse": float(np.median(inv)), "forward": float(np.median(fwd))}


def newton_steps(model, tr):
    mech = mechanism_for(model)
    if mech.name != "generic":
        return None
    from pkmdyn.mechanisms.generic import kernel as K

    geo, idx = K.params(mech)
    ks = np.zeros(K.state_size(idx))
    steps = []
    for q in tr.q:
        st, n = K.positions(geo, idx, np.ascontiguousarray(q), ks)
        if st != 0:
            raise RuntimeError(f"kernel status {st}")
        steps.append(n)
    return {"median": float(np.median(steps[1:])), "max": int(max(steps[1:])), "first": steps[0]}


def main(quick: bool = False) -> None:
    import mujoco

    from pkmdyn.io.mjcf import write_mjcf

    n = 200 if quick else 2000
    data = json.loads(OUT.read_text()) if OUT.exists() else {}
    head = (
        f"{'preset':8} {'mj_inverse':>10} {'inverse':>9} {'ratio':>6} {'mj_forward':>10} "
        f"{'forward':>9} {'ratio':>6} {'prep inv':>8} {'ratio':>6} {'prep fwd':>8} {'ratio':>6} "
        f"{'warm fwd':>8} {'ratio':>6} {'inv, no fr':>10} {'ratio':>6} {'fwd, no fr':>10} "
        f"{'ratio':>6} {'solves':>6} "
        f"{'batch/s':>9} {'per mj_inv':>10} {'loop/step':>9} {'mj_step':>7} {'ratio':>6} "
        f"{'newton':>7}"
    )
    print(
        'one pose [µs], pkmdyn friction-converged with every reaction ("no fr": frictionless, '
        "every reaction; solves: friction solves inverse/forward); MuJoCo frictionless"
    )
    print(head)
    for name in preset_names():
        model = pkmdyn.load_model(name)
        tr = pkmdyn.default_path(model)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"{name}.xml"
            write_mjcf(model, path)
            mm = mujoco.MjModel.from_xml_path(str(path))
        d = mujoco.MjData(mm)
        if mm.nkey:
            mujoco.mj_resetDataKeyframe(mm, d, 0)
        mujoco.mj_forward(mm, d)
        s = Solver(model, "numba")
        # 200 consecutive samples from a third of the way along the default path
        k = tr.t.size // 3
        sl = slice(k, min(k + 200, tr.t.size))
        Q, Qd, Qdd = (np.ascontiguousarray(x[sl], dtype=float) for x in (tr.q, tr.qd, tr.qdd))
        we = model.wrench_ext
        wec = None if we is None else np.ascontiguousarray(we, dtype=float)
        Tau = s.inverse(Q, Qd, Qdd, we)
        s.forward(Q[0], Qd[0], Tau[0], we)
        ws = s.workspace(outputs="all")
        wsw = s.workspace(outputs="tau", warm_start=True)
        ws0 = s.workspace(friction=False, outputs="all")
        ts = range(len(Q))
        t = per_call_rounds(
            [
                partial(mujoco.mj_inverse, mm, d),
                partial(mujoco.mj_forward, mm, d),
                [partial(s.inverse, Q[i], Qd[i], Qdd[i], we, outputs="all") for i in ts],
                [partial(s.forward, Q[i], Qd[i], Tau[i], we) for i in ts],
                [partial(s.inverse_into, ws, Q[i], Qd[i], Qdd[i], wec) for i in ts],
                [partial(s.forward_into, ws, Q[i], Qd[i], Tau[i], wec) for i in ts],
                [partial(s.forward_into, wsw, Q[i], Qd[i], Tau[i], wec) for i in ts],
                [partial(s.inverse_into, ws0, Q[i], Qd[i], Qdd[i], wec) for i in ts],
                [partial(s.forward_into, ws0, Q[i], Qd[i], Tau[i], wec) for i in ts],
            ],
            n,
        )  # fmt: skip
        mj_inv, mj_fwd, inv, fwd, pinv, pfwd, pfwd_w, pinv0, pfwd0 = t.min(axis=0)
        # the ratios: medians over the rounds of the ratio within each round
        r_inv, r_fwd, r_pinv, r_pfwd, r_pfwd_w, r_pinv0, r_pfwd0 = (
            float(np.median(t[:, i] / t[:, j]))
            for i, j in ((2, 0), (3, 1), (4, 0), (5, 1), (6, 1), (7, 0), (8, 1))
        )
        solves = friction_solves(s, ws, Q, Qd, Qdd, Tau, wec)
        reps = 1 if quick else 3
        sps, per_mj, per_mj_rounds = batch_rounds(s, tr, we, mm, d, n, 2 if quick else 7)
        steps = newton_steps(model, tr)
        loop = closed_loop(model, mm, reps)
        entry = {
            "mj_inverse_us": mj_inv,
            "mj_forward_us": mj_fwd,
            "inverse_us": inv,
            "forward_us": fwd,
            "ratio_inverse": r_inv,
            "ratio_forward": r_fwd,
            "prepared_inverse_us": pinv,
            "prepared_forward_us": pfwd,
            "ratio_prepared_inverse": r_pinv,
            "ratio_prepared_forward": r_pfwd,
            "prepared_forward_warm_us": pfwd_w,
            "ratio_prepared_forward_warm": r_pfwd_w,
            "prepared_inverse_frictionless_us": pinv0,
            "ratio_prepared_inverse_frictionless": r_pinv0,
            "prepared_forward_frictionless_us": pfwd0,
            "ratio_prepared_forward_frictionless": r_pfwd0,
            "friction_solves": solves,
            "batch_samples_per_s": sps,
            "batch_per_mj_inverse": per_mj,
            "batch_per_mj_inverse_rounds": per_mj_rounds,
            "closed_loop": loop,
            "newton_steps": steps,
            "mechanism": model.mechanism,
        }
        data.setdefault(name, {})["mujoco"] = entry
        ns = "-" if steps is None else f"{steps['median']:.0f}/{steps['max']}"
        print(
            f"{name:8} {mj_inv:10.2f} {inv:9.1f} {r_inv:6.1f} {mj_fwd:10.2f} {fwd:9.1f} "
            f"{r_fwd:6.1f} {pinv:8.1f} {r_pinv:6.1f} {pfwd:8.1f} "
            f"{r_pfwd:6.1f} {pfwd_w:8.1f} {r_pfwd_w:6.1f} {pinv0:10.1f} {r_pinv0:6.1f} "
            f"{pfwd0:10.1f} {r_pfwd0:6.1f} {solves['inverse']:3.0f}/{solves['forward']:<2.0f} "
            f"{sps:9.0f} {per_mj:10.2f} "
            f"{loop['pkmdyn_us_per_step']:9.1f} {loop['mj_step_us']:7.2f} {loop['ratio']:6.1f} "
            f"{ns:>7}"
        )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(data, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main(quick="--quick" in sys.argv)
