"""The Python API's edge (issue 18, item 1): every public entry point x every class of bad argument.

Each test id is one (entry point, argument, class). The expectation of a class is one of

* ``refuse``: an :class:`~pkmdyn.InputError` whose message names the argument (as a word), or
* ``same``: exactly the answer of a reference input, compared bit for bit
  (``np.testing.assert_array_equal``). The reference of ``float32`` is the float32 values cast
  to float64, of ``int`` the integers as float64, of a view, a Fortran-order copy or a list the
  clean float64 C-contiguous array; of ``1d`` for an argument with a per-sample row (a wrench,
  tau) the row repeated for every sample (the documented meaning of a (k,) row).

Entry points with a backend option (``Solver``, ``Solver.inverse``, ``Solver.forward``,
``simulate``) run every case on ``"numpy"`` and ``"numba"``: both must raise the same error class
with the same message, or give the same answer (``RTOL`` relative to the largest magnitude, the
round-off contract of tests/test_compiled.py; the closed loop's contract is ``RTOL_SIM``,
tests/test_compiled_sim.py). The others have one implementation (numpy).

Small N (5 samples) so that the whole matrix runs in seconds once numba is compiled.
"""

from __future__ import annotations

import dataclasses
import functools
import re

import numpy as np
import pytest

import pkmdyn
from pkmdyn import InputError, SolverOptions

N = 5
RTOL = 1e-12
RTOL_SIM = 1e-12
BACKENDS = ("numpy", "numba")


# ------------------------------------------------------------------ the data of the clean calls


@functools.cache
def data():
    from pkmdyn.mechanisms import mechanism_for
    from pkmdyn.sim import Gains, make_controller, true_friction_plant

    model = pkmdyn.load_model("lomp")
    tr = pkmdyn.paper_circle(model, dt=1e-3, duration=(N - 1) * 1e-3)
    assert tr.size == N
    we = np.r_[model.load_force, model.load_moment]
    W = we * (1.0 + 0.1 * np.arange(N))[:, None]  # a different wrench at every sample
    res = pkmdyn.inverse_dynamics(model, tr.q, tr.qd, tr.qdd, wrench_ext=W)
    bodies = mechanism_for(model).inverse(tr.q, tr.qd, tr.qdd).bodies
    # identification: a path that excites every group (21 samples of the default path)
    id_tr = pkmdyn.default_path(model, dt=0.05).until(1.0)
    id_W = we * (1.0 + 0.01 * np.arange(id_tr.size))[:, None]
    id_tau = pkmdyn.inverse_dynamics(model, id_tr.q, id_tr.qd, id_tr.qdd, wrench_ext=id_W).tau
    gains = Gains(kp=(4e4, 4e4, 4e5), kv=(4e2, 4e2, 4e3))
    ctrl = [make_controller("feedforward_pd", model, tr, gains=gains, wrench_ext=we)]
    return {
        "model": model,
        "tr": tr,
        "we": we,
        "W": W,
        "tau": res.tau,
        "bodies": bodies,
        "id_tr": id_tr,
        "id_tau": id_tau,
        "id_W": id_W,
        "plant": true_friction_plant(model),
        "ctrl": ctrl,
    }


@functools.cache
def solver(backend, **kw):
    return pkmdyn.Solver(data()["model"], backend, **kw)


# ------------------------------------------------------------------ the entry points
# Each entry: clean(d) -> dict of keyword arguments; run(args, backend) -> tuple of arrays;
# arrays: {name: kind}; options: {name: [(class, value), ...]} refused naming the option.
# kinds: "state" (N, n), 1-D refused; "rows" (N, k), a (k,) row is one for all samples;
# "vector" a fixed (k,); "times" (N,).


def _m(a):
    """The arguments with the clean model unless the case replaces it."""
    return {"model": data()["model"], **a}


def _traj(a):
    return pkmdyn.Trajectory(a["t"], a["q"], a["qd"], a["qdd"])


def _fields(obj, names):
    return tuple(np.asarray(getattr(obj, n)) for n in names)


def _identify(a, _):
    from pkmdyn.studies.identify import identify

    r = identify(**_m(a))
    return (r.tau_fit, np.array([[g["mu_c"], g["mu_v"]] for g in r.groups.values()], float))


def _simulate(a, backend):
    from pkmdyn.sim import simulate

    r = simulate(**{"backend": backend, **a})
    return r.q, r.qd, r.tau


#: bad values of a time step [s] (paper_circle and default_path)
BAD_STEP = [
    ("negative", -0.05),
    ("nan", float("nan")),
    ("inf", float("inf")),
    ("zero", 0.0),
    ("string", "0.05"),
]

ENTRIES = {
    "load_model": dict(
        clean=lambda d: {"name_or_path": "lomp"},
        run=lambda a, b: (np.array([float(len(pkmdyn.load_model(**a).bodies))]),),
        arrays={},
        options={
            "name_or_path": [
                ("none", None),
                ("int", 3),
                ("float_nan", float("nan")),
                ("bool", True),
                ("complex", 1j),
                ("list", ["lomp"]),
                ("object_array", np.array(["lomp"], object)),
                ("bytes", b"lomp"),
            ],
        },
    ),
    "Solver": dict(
        clean=lambda d: {},
        run=lambda a, b: (
            pkmdyn.Solver(**{"model": data()["model"], "backend": b, **a}).inverse(
                data()["tr"].q, data()["tr"].qd, data()["tr"].qdd, data()["W"]
            ),
        ),
        arrays={},
        backends=True,
        options={
            "backend": [("unknown", "cuda"), ("none", None), ("int", 3), ("upper", "NUMPY")],
            "options": [("dict", {"rtol": 1e-9}), ("string", "full")],
            "chunk": [("zero", 0), ("float", 2.5), ("string", "8"), ("bool", True)],
            "kinematics": [("unknown", "fast"), ("none", None)],
            "newton": [("string", "no"), ("int", 2)],
            "model": [("string", "lomp"), ("none", None)],
        },
    ),
    "Solver.inverse": dict(
        clean=lambda d: {
            "q": d["tr"].q,
            "qd": d["tr"].qd,
            "qdd": d["tr"].qdd,
            "wrench_ext": d["W"],
        },
        run=lambda a, b: (solver(b).inverse(**a),),
        arrays={"q": "state", "qd": "state", "qdd": "state", "wrench_ext": "rows"},
        backends=True,
        options={
            "outputs": [("unknown", "wrench"), ("none", None)],
            "friction": [("string", "no"), ("none", None), ("array", np.array([1.0, 0.0]))],
        },
    ),
    "Solver.forward": dict(
        clean=lambda d: {"q": d["tr"].q, "qd": d["tr"].qd, "tau": d["tau"], "wrench_ext": d["W"]},
        run=lambda a, b: (solver(b).forward(**a),),
        arrays={"q": "state", "qd": "state", "tau": "rows", "wrench_ext": "rows"},
        backends=True,
        options={"friction": [("string", "no"), ("none", None)]},
    ),
    "inverse_dynamics": dict(
        clean=lambda d: {
            "q": d["tr"].q,
            "qd": d["tr"].qd,
            "qdd": d["tr"].qdd,
            "wrench_ext": d["W"],
            "t": d["tr"].t,
        },
        run=lambda a, b: _fields(pkmdyn.inverse_dynamics(**_m(a)), ("tau", "wrench", "friction")),
        arrays={"q": "state", "qd": "state", "qdd": "state", "wrench_ext": "rows", "t": "times"},
        options={
            "chunk": [("zero", 0), ("float", 2.5), ("string", "8")],
            "options": [("dict", {"rtol": 1e-9})],
            "friction": [("string", "no"), ("none", None)],
            "model": [("string", "lomp"), ("none", None)],
        },
    ),
    "forward_dynamics": dict(
        clean=lambda d: {
            "q": d["tr"].q,
            "qd": d["tr"].qd,
            "tau": d["tau"],
            "wrench_ext": d["W"],
            "t": d["tr"].t,
        },
        run=lambda a, b: (pkmdyn.forward_dynamics(**_m(a)).qdd,),
        arrays={"q": "state", "qd": "state", "tau": "rows", "wrench_ext": "rows", "t": "times"},
        options={
            "options": [("dict", {"rtol": 1e-9})],
            "friction": [("string", "no")],
            "model": [("string", "lomp")],
        },
    ),
    "joint_space": dict(
        clean=lambda d: {"q": d["tr"].q, "qd": d["tr"].qd, "wrench_ext": d["W"], "t": d["tr"].t},
        run=lambda a, b: _fields(pkmdyn.joint_space(**_m(a)), ("M", "h", "g", "Q_ext", "J")),
        arrays={"q": "state", "qd": "state", "wrench_ext": "rows", "t": "times"},
        options={"model": [("string", "lomp"), ("none", None)]},
    ),
    "solve_reactions": dict(
        clean=lambda d: {"motion": d["bodies"], "wrench_ext": d["W"], "t": d["tr"].t},
        run=lambda a, b: _fields(pkmdyn.solve_reactions(**_m(a)), ("tau", "wrench")),
        arrays={"wrench_ext": "rows", "t": "times"},
        options={
            "motion": [("none", None), ("string", "bodies"), ("array", np.zeros((N, 3)))],
            "options": [("dict", {"rtol": 1e-9})],
            "friction": [("string", "no")],
        },
    ),
    "simulate": dict(
        clean=lambda d: {
            "plant": d["plant"],
            "controllers": d["ctrl"],
            "traj": d["tr"],
            "wrench_ext": d["we"],
            "dt_plant": 1e-3,
        },
        run=_simulate,
        arrays={"wrench_ext": "vector"},
        backends=True,
        options={
            "dt_plant": [
                ("negative", -1e-3),
                ("nan", float("nan")),
                ("inf", float("inf")),
                ("zero", 0.0),
                ("string", "1e-3"),
                ("none", None),
            ],
            "friction_rtol": [
                ("negative", -1e-10),
                ("nan", float("nan")),
                ("string", "1e-10"),
                ("none", None),
            ],
            "method": [("unknown", "leapfrog"), ("none", None)],
            "backend": [("unknown", "cuda"), ("none", None)],
            "traj": [("none", None), ("string", "circle")],
            "controllers": [("none", None), ("empty", []), ("string", "pd")],
            "plant": [("none", None), ("model", "lomp")],
        },
    ),
    "identify": dict(
        clean=lambda d: {
            "traj": d["id_tr"],
            "tau_measured": d["id_tau"],
            "wrench_ext": d["id_W"],
            "groups": "all",
        },
        run=_identify,
        arrays={"tau_measured": "state", "wrench_ext": "rows"},
        options={
            "tol": [("negative", -1e-10), ("nan", float("nan")), ("string", "1e-10")],
            "max_iter": [("zero", 0), ("float", 2.5), ("string", "20")],
            "rcond": [("negative", -1.0), ("nan", float("nan")), ("string", "1e-9")],
            "rel_std_max": [("negative", -1.0), ("nan", float("nan")), ("string", "0.01")],
            "groups": [("unknown", "bearing"), ("none", None)],
            "law": [("unknown", "viscous")],
            "v_r": [("negative", -1e-3), ("nan", float("nan")), ("string", "1e-3")],
            "traj": [("none", None), ("string", "circle")],
            "options": [("dict", {"rtol": 1e-9})],
        },
    ),
    "Trajectory": dict(
        clean=lambda d: {"t": d["tr"].t, "q": d["tr"].q, "qd": d["tr"].qd, "qdd": d["tr"].qdd},
        run=lambda a, b: _fields(_traj(a), ("t", "q", "qd", "qdd")),
        arrays={"t": "times", "q": "state", "qd": "state", "qdd": "state"},
        options={},
    ),
    "paper_circle": dict(
        clean=lambda d: {
            "centre": np.array([0.0, 0.05, 1.2]),
            "radius": 0.3,
            "duration": 0.2,
            "dt": 0.05,
        },
        run=lambda a, b: _fields(pkmdyn.paper_circle(**_m(a)), ("t", "q", "qd", "qdd")),
        arrays={"centre": "vector"},
        options={
            "radius": [
                ("negative", -0.1),
                ("nan", float("nan")),
                ("inf", float("inf")),
                ("string", "0.3"),
                ("none", None),
            ],
            "period": [("negative", -1.0), ("nan", float("nan")), ("zero", 0.0), ("string", "1")],
            "duration": [
                ("negative", -1.0),
                ("nan", float("nan")),
                ("inf", float("inf")),
                ("string", "1"),
            ],
            "dt": [*BAD_STEP, ("none", None)],
            "model": [("string", "lomp"), ("none", None)],
        },
    ),
    "default_path": dict(
        clean=lambda d: {"dt": 0.05},
        run=lambda a, b: _fields(pkmdyn.default_path(**_m(a)), ("t", "q", "qd", "qdd")),
        arrays={},
        options={
            "dt": [*BAD_STEP, ("bool", True)],
            "model": [("string", "lomp"), ("none", None)],
        },
    ),
    "read_trajectory": dict(
        clean=lambda d: {"path": _csv_file()},
        run=lambda a, b: _fields(pkmdyn.read_trajectory(**_m(a)), ("t", "q", "qd", "qdd")),
        arrays={},
        options={
            "path": [("none", None), ("int", 3), ("list", ["a.csv"])],
            "smooth_hz": [
                ("negative", -5.0),
                ("nan", float("nan")),
                ("zero", 0.0),
                ("string", "5"),
            ],
            "model": [("string", "lomp"), ("none", None)],
        },
    ),
}


@functools.cache
def _csv_file():
    import tempfile
    from pathlib import Path

    d = data()
    tr = pkmdyn.paper_circle(d["model"], dt=0.01, duration=0.5)
    f = Path(tempfile.mkdtemp(prefix="pkmdyn-edges-")) / "q.csv"
    np.savetxt(
        f,
        np.column_stack([tr.t, tr.q]),
        delimiter=",",
        header="t,alpha,beta,l4",
        comments="",
        fmt="%.17g",
    )
    return f


# ------------------------------------------------------------------ the classes of argument


def _ragged(x):
    rows = np.atleast_2d(x).tolist()
    if np.ndim(x) == 1:
        return [x.tolist()[0], x.tolist()[1:]]
    return [rows[0][:-1], *rows[1:]]


def _bad_value(x, v):
    y = np.array(x, dtype=float, copy=True)
    y.flat[min(1, y.size - 1)] = v
    return y


def _plus_row(x):
    return np.concatenate([x, x[-1:]], axis=0)


def _ints(x):
    """Whole numbers near x; a time axis (1-D, increasing) as whole milliseconds."""
    if x.ndim == 1 and x.size == N and np.all(np.diff(x) > 0):
        return np.round(x * 1e3)
    return np.round(x)


#: class -> (make value from the clean array, expectation, reference value or None)
REFUSED = {
    "string": lambda x: "abc",
    "none": lambda x: None,
    "str_array": lambda x: np.asarray(x).astype(str),
    "ragged": _ragged,
    "complex": lambda x: np.asarray(x) + 0.5j,
    "complex_zero_imag": lambda x: np.asarray(x).astype(complex),
    "object": lambda x: np.asarray(x).astype(object),
    "extra_row": _plus_row,
    "missing_row": lambda x: x[:-1],
    "nan": lambda x: _bad_value(x, np.nan),
    "inf": lambda x: _bad_value(x, -np.inf),
    "bool": lambda x: np.asarray(x) > np.mean(x),
    "0d": lambda x: np.float64(np.ravel(x)[0]),
    "3d": lambda x: np.asarray(x)[None],
}
ACCEPTED = {
    "float32": (lambda x: x.astype(np.float32), lambda x: x.astype(np.float32).astype(float)),
    "view": (lambda x: np.repeat(x, 2, axis=0)[::2], lambda x: x),
    "reversed_view": (lambda x: x[::-1].copy()[::-1], lambda x: x),
    "fortran": (np.asfortranarray, lambda x: x),
    # integers: of the values as they are (times in ms, else rounded to whole units)
    "int": (lambda x: _ints(x).astype(np.int64), lambda x: _ints(x)),
    "list": (lambda x: x.tolist(), lambda x: x),
    "tuple": (lambda x: tuple(map(tuple, x)) if x.ndim == 2 else tuple(x), lambda x: x),
}
ONE_ROW = {"rows": "same"}  # "1d" of a per-sample row: one row for all samples


def classes_of(kind, optional):
    out = []
    for c in REFUSED:
        if c == "none" and optional:
            continue  # None is the documented default of an optional argument
        out.append(c)
    out += list(ACCEPTED)
    if kind in ("state", "rows"):
        out.append("1d")
    return out


OPTIONAL = {"wrench_ext", "t"}


@dataclasses.dataclass(frozen=True)
class Case:
    entry: str
    arg: str
    cls: str
    value: object = None  # options: the bad value

    @property
    def id(self):
        return f"{self.entry}-{self.arg}-{self.cls}"


CASES = []
for _e, _spec in ENTRIES.items():
    for _a, _kind in _spec["arrays"].items():
        for _c in classes_of(_kind, _a in OPTIONAL):
            CASES.append(Case(_e, _a, _c))
    for _a, _vals in _spec["options"].items():
        for _c, _v in _vals:
            CASES.append(Case(_e, _a, "option-" + _c, _v))


# ------------------------------------------------------------------ running and comparing


def outcome(entry, args, backend):
    """("ok", arrays) or ("error", class, message)."""
    try:
        return ("ok", tuple(np.asarray(r) for r in ENTRIES[entry]["run"](args, backend)))
    except Exception as exc:  # every error is compared, pkmdyn's or not
        return ("error", type(exc), str(exc))


def _rel(a, b):
    scale = max(np.abs(b).max(), 1e-300) if b.size else 1.0
    return float(np.abs(a - b).max() / scale) if b.size else 0.0


def assert_same_across_backends(got, entry):
    (b0, o0), (b1, o1) = got.items()
    assert o0[0] == o1[0], f"{b0}: {o0[1:]}, {b1}: {o1[1:]}"
    if o0[0] == "error":
        assert (o0[1], o0[2]) == (o1[1], o1[2]), f"{b0}: {o0[1:]}, {b1}: {o1[1:]}"
        return
    tol = RTOL_SIM if entry == "simulate" else RTOL
    for a, b in zip(o0[1], o1[1], strict=True):
        assert a.shape == b.shape
        assert _rel(a, b) <= tol, (b0, b1, _rel(a, b))


def make_args(case: Case):
    """(arguments of the case, expectation, arguments of the reference or None)."""
    args = dict(ENTRIES[case.entry]["clean"](data()))
    if case.cls.startswith("option-"):
        args[case.arg] = case.value
        return args, "refuse", None
    x = np.asarray(args[case.arg], dtype=float)
    kind = ENTRIES[case.entry]["arrays"][case.arg]
    if case.cls in REFUSED:
        args[case.arg] = REFUSED[case.cls](x)
        return args, "refuse", None
    if case.cls == "1d":
        args[case.arg] = x[0]
        if ONE_ROW.get(kind) == "same":
            ref = dict(args)
            ref[case.arg] = np.repeat(x[:1], x.shape[0], axis=0)
            return args, "same", ref
        return args, "refuse", None
    make, reference = ACCEPTED[case.cls]
    args[case.arg] = make(x)
    ref = dict(args)
    ref[case.arg] = np.ascontiguousarray(reference(x), dtype=float)
    return args, "same", ref


def names_argument(message: str, name: str) -> bool:
    return re.search(rf"(?<![\w.]){re.escape(name)}(?!\w)", message) is not None


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_api_edge(case):
    spec = ENTRIES[case.entry]
    backends = BACKENDS if spec.get("backends") else ("numpy",)
    args, expect, ref = make_args(case)
    got = {b: outcome(case.entry, args, b) for b in backends}
    if len(backends) == 2:
        assert_same_across_backends(got, case.entry)
    for b in backends:
        o = got[b]
        if expect == "refuse":
            assert o[0] == "error", f"{b}: accepted {case.cls} {case.arg}"
            assert issubclass(o[1], InputError), f"{b}: {o[1].__name__}: {o[2]}"
            assert names_argument(o[2], case.arg), f"{b}: does not name {case.arg!r}: {o[2]}"
            assert "\n" not in o[2]
        else:
            r = outcome(case.entry, ref, b)
            assert r[0] == "ok", f"{b}: the reference failed: {r[1:]}"
            assert o[0] == "ok", f"{b}: {o[1].__name__}: {o[2]}"
            for a, want in zip(o[1], r[1], strict=True):
                np.testing.assert_array_equal(a, want)


def test_the_matrix_covers_every_entry_point_and_class():
    entries = {c.entry for c in CASES}
    assert entries == set(ENTRIES)
    classes = {c.cls for c in CASES if not c.cls.startswith("option-")}
    assert set(REFUSED) | set(ACCEPTED) | {"1d"} <= classes
    assert len(CASES) > 300


def test_clean_calls_agree_across_backends():
    for entry, spec in ENTRIES.items():
        if spec.get("backends"):
            args = spec["clean"](data())
            got = {b: outcome(entry, args, b) for b in BACKENDS}
            assert got["numpy"][0] == "ok", (entry, got["numpy"][1:])
            assert_same_across_backends(got, entry)


def test_solver_options_are_checked():
    with pytest.raises(InputError, match="rtol"):
        SolverOptions(rtol=-1.0)


# ------------------------------------------------------------------ identify: nothing to fit


def _at_rest():
    """21 samples at the first pose of the default path, every rate and acceleration zero."""
    d = data()
    tr = d["id_tr"]
    q = np.repeat(tr.q[:1], tr.size, axis=0)
    rest = pkmdyn.Trajectory(tr.t, q, np.zeros_like(q), np.zeros_like(q), "at rest")
    we = d["we"]
    tau = pkmdyn.inverse_dynamics(d["model"], rest.q, rest.qd, rest.qdd, wrench_ext=we).tau
    return rest, tau


@pytest.mark.parametrize("law", ["coulomb_viscous", "stribeck"])
@pytest.mark.parametrize("groups", ["type", "joint", "all"])
def test_identify_refuses_data_that_identify_nothing(groups, law):
    """At rest no joint moves: no coefficient can be fitted. Before, every group came back
    ``None`` with a normal return (the CLI exited 0 and wrote an identified model)."""
    from pkmdyn.studies.identify import identify

    rest, tau = _at_rest()
    assert np.abs(tau).max() > 100.0  # the static forces are there; the rates are not
    with pytest.raises(
        InputError,
        match="no friction coefficient is identifiable from these 21 samples: no joint moves",
    ):
        identify(data()["model"], rest, tau, wrench_ext=data()["we"], groups=groups, law=law)
    with pytest.raises(InputError, match="tau_measured is zero at all 21 samples"):
        identify(data()["model"], data()["id_tr"], np.zeros((21, 3)), wrench_ext=data()["we"])


def _csv(path, header, cols):
    np.savetxt(path, np.column_stack(cols), delimiter=",", header=header, comments="", fmt="%.17g")
    return path


@pytest.mark.parametrize("case", ["at_rest", "zero_forces"])
def test_cli_identify_of_data_that_identify_nothing(case, tmp_path, capsys):
    from conftest import cli

    rest, tau = _at_rest()
    tr = rest if case == "at_rest" else pkmdyn.default_path(data()["model"], dt=0.01).until(1.0)
    if case == "zero_forces":
        tau = np.zeros((tr.size, 3))
    f = _csv(tmp_path / "q.csv", "t,alpha,beta,l4", [tr.t, tr.q])
    m = _csv(tmp_path / "tau.csv", "t,tau1,tau2,tau3", [tr.t, tau])
    code, out, err = cli(
        capsys, "identify", "--trajectory", f, "--measured", m, "--out", tmp_path / "o"
    )
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    want = {"at_rest": "no joint moves", "zero_forces": "tau_measured is zero at all"}[case]
    assert want in err, err
    assert not (tmp_path / "o").exists()  # nothing written: no meaningless numbers on disk


# ------------------------------------------------------------------ a model without mass


@functools.cache
def _massless_file():
    import tempfile
    from importlib import resources
    from pathlib import Path

    text = resources.files("pkmdyn.model.presets").joinpath("lomp.toml").read_text()
    text, n = re.subn(r"\bmass = [0-9.]+", "mass = 0.0", text)
    assert n > 10
    f = Path(tempfile.mkdtemp(prefix="pkmdyn-massless-")) / "massless.toml"
    f.write_text(text)
    return f


MASSLESS = (
    r"forward dynamics at sample 0: the mass matrix M\(q\) is singular \(eigenvalues 0 to 0\): "
    r"some coordinate moves no mass or inertia; bodies of zero mass: 0\(housing1\), "
)


def test_massless_model_loads_for_statics_and_refuses_forward_dynamics():
    """A model whose moving bodies all have mass 0 is a valid statics model (inverse dynamics:
    the forces are the load's and friction's only), but forward dynamics and simulation need
    M(q) positive definite: a ModelError naming the sample, the massless bodies and the field,
    the same on both backends (before: "reaction system singular at sample 0", no reason)."""
    from pkmdyn.dynamics import singular_mass_matrix

    m = pkmdyn.load_model(_massless_file())
    assert m.total_mass == 0.0
    tr = data()["tr"]
    res = pkmdyn.inverse_dynamics(m, tr.q, tr.qd, tr.qdd, wrench_ext=np.zeros(6), friction=False)
    np.testing.assert_array_equal(res.tau, 0.0)  # nothing to carry: exactly zero
    with pytest.raises(pkmdyn.ModelError, match=MASSLESS):
        pkmdyn.forward_dynamics(m, tr.q, tr.qd, np.zeros(3))
    msgs = set()
    for b in BACKENDS:
        with pytest.raises(pkmdyn.ModelError, match=MASSLESS) as ex:
            pkmdyn.Solver(m, b).forward(tr.q, tr.qd, np.zeros(3))
        msgs.add(str(ex.value))
    assert len(msgs) == 1
    # the check has no false alarm: lomp's massless sleeve is carried by its branch
    assert singular_mass_matrix(data()["model"], tr.q) is None
    assert singular_mass_matrix(m, tr.q)[0] == 0


def test_massless_model_refuses_simulation_on_both_backends(tmp_path, capsys):
    from conftest import cli
    from pkmdyn.sim import Gains, make_controller, simulate, true_friction_plant

    m = pkmdyn.load_model(_massless_file())
    tr = data()["tr"]
    ctrl = [make_controller("feedforward_pd", m, tr, gains=Gains((1e4,) * 3, (1e2,) * 3))]
    msgs = set()
    for b in BACKENDS:
        with pytest.raises(
            pkmdyn.ModelError, match="the plant cannot be simulated from t = 0 s: the mass matrix M"
        ) as ex:
            simulate(true_friction_plant(m), ctrl, tr, dt_plant=1e-3, backend=b)
        msgs.add(str(ex.value))
    assert len(msgs) == 1
    code, _, err = cli(
        capsys,
        "control",
        "--model",
        _massless_file(),
        "--duration",
        "0.01",
        "--out",
        tmp_path / "o",
    )
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1, err
    assert "bodies of zero mass" in err and "reaction system singular" not in err


def test_negative_mass_is_refused_at_load(tmp_path):
    text = _massless_file().read_text().replace("mass = 0.0", "mass = -1.0", 1)
    f = tmp_path / "negative.toml"
    f.write_text(text)
    with pytest.raises(
        pkmdyn.ModelError,
        match=r"field 'bodies\[0\]\(housing1\)\.parts\[0\]\."
        r"mass': Input should be greater than or equal to 0",
    ):
        pkmdyn.load_model(f)
