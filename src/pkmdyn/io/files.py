"""File output and input at the edge: tables (CSV or Parquet) with column guides, trajectory,
load and gains files.

Every table written here has two companions: ``<name>.columns.csv`` (column, unit, description)
and ``<name>.schema.json`` (the same guide as a Frictionless Table Schema), so the units of every
column are stated beside the data.
"""

from __future__ import annotations

import csv
from os import PathLike
from pathlib import Path

import numpy as np

from .._checks import flag, real_number
from ..errors import InputError
from ..mechanisms import mechanism_for
from ..table import Table
from ..trajectory import Trajectory, check_derivative_columns, derivatives, validate_time
from .parquet import write_parquet, write_table_schema

__all__ = [
    "TABLE_FORMATS",
    "check_gains",
    "check_wrench",
    "load_function",
    "read_columns",
    "read_gains",
    "read_load_csv",
    "read_measured_forces",
    "read_trajectory",
    "write_guides",
    "write_table",
]


TABLE_FORMATS = ("csv", "parquet")


def write_table(path, table: Table, *, format: str = "csv") -> Path:
    """Write a :class:`~pkmdyn.table.Table` as CSV or Parquet, with its column guides beside it.

    Parameters
    ----------
    path : str or Path
        The table file. For ``format="parquet"`` its suffix is replaced by ``.parquet``
        (``dynamics.csv`` -> ``dynamics.parquet``).
    table : Table
        Every column needs a guide entry (unit, description).
    format : {"csv", "parquet"}
        CSV: every value as ``%.10g`` under a header line of the column names. Parquet
        (pyarrow, :func:`pkmdyn.io.parquet.write_parquet`): the columns with their dtype, units
        and descriptions in the field metadata.

    Beside the table, always: ``<stem>.columns.csv`` (column, unit, description) and
    ``<stem>.schema.json``, the Frictionless Table Schema of the columns (each field: name,
    type, unit, description; :func:`pkmdyn.io.parquet.table_schema`).

    Returns
    -------
    Path
        The ``.columns.csv`` guide file.

    Raises
    ------
    InputError
        An unknown ``format``.
    ValueError
        A column without a guide entry.
    """
    if format not in TABLE_FORMATS:
        raise InputError(f"unknown table format '{format}' (known: {', '.join(TABLE_FORMATS)})")
    columns, guide = table.columns, table.guide
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(columns)
    missing = [c for c in names if c not in guide]
    if missing:
        raise ValueError(f"no column guide for {missing}")
    if format == "csv":
        with path.open("w") as fh:
            fh.write(",".join(names) + "\n")
            append_rows(fh, table)
    else:
        path = path.with_suffix(".parquet")
        write_parquet(path, table)
    return write_guides(path, table)


def append_rows(fh, table: Table) -> None:
    """Append the rows of ``table`` to an open CSV file (``%.10g``, comma-separated, no
    header): the body of :func:`write_table`, also used to stream a table block by block."""
    data = np.column_stack([np.asarray(table.columns[c], float) for c in table.names])
    rows = 4096  # the bytes of np.savetxt(fh, data, delimiter=",", fmt="%.10g"), faster
    line = ",".join(["%.10g"] * data.shape[1]) + "\n"
    for a in range(0, data.shape[0], rows):
        chunk = data[a : a + rows]
        fh.write((line * chunk.shape[0]) % tuple(chunk.ravel().tolist()))


def write_guides(path, table: Table) -> Path:
    """The column guides beside a table file: ``<stem>.columns.csv`` (column, unit,
    description) and ``<stem>.schema.json`` (Frictionless Table Schema). Returns the first."""
    path = Path(path)
    gpath = path.with_name(path.stem + ".columns.csv")
    with gpath.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["column", "unit", "description"])
        for c in table.names:
            w.writerow([c, *table.guide[c]])
    write_table_schema(path.with_name(path.stem + ".schema.json"), table)
    return gpath


def read_columns(path, what: str, *, min_rows: int) -> dict[str, np.ndarray]:
    """Numeric columns of a CSV file (UTF-8, a leading BOM allowed; header line first; lines
    starting with ``#`` skipped).

    Raises InputError naming the file, column, sample (and time, with a ``t`` column) for a
    missing file, text that is not UTF-8, a short file, a column named twice, a ragged line, a
    non-number, NaN or an infinite value.
    """
    import io

    from .._toml import read_text

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such {what} file")
    text = read_text(path)  # InputError naming the file and line for text that is not UTF-8
    fast = _read_fast(text, min_rows)
    if fast is not None:
        return fast
    rows = [r for r in csv.reader(io.StringIO(text, newline="")) if r]
    rows = [r for r in rows if not r[0].lstrip().startswith("#")]
    if len(rows) < min_rows + 1:
        raise InputError(f"{path}: needs a header line and at least {min_rows} data line(s)")
    header = [h.strip() for h in rows[0]]
    seen: dict[str, int] = {}
    for c, h in enumerate(header):
        if h in seen:
            raise InputError(
                f"{path}: column '{h}' is named twice in the header (columns {seen[h] + 1} "
                f"and {c + 1}); every column needs its own name"
            )
        seen[h] = c
    vals = np.empty((len(rows) - 1, len(header)))
    for k, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise InputError(f"{path}: sample {k}: {len(row)} values for {len(header)} columns")
        for c, v in enumerate(row):
            try:
                vals[k, c] = float(v)
            except ValueError:
                raise InputError(
                    f"{path}: column '{header[c]}', sample {k}: '{v}' is not a number"
                ) from None
    bad = ~np.isfinite(vals)
    if bad.any():
        k, c = (int(i[0]) for i in np.nonzero(bad))
        at = f" (t = {vals[k, header.index('t')]:.9g} s)" if "t" in header else ""
        raise InputError(
            f"{path}: column '{header[c]}', sample {k}{at}: value {vals[k, c]} is not finite"
        )
    return {h: vals[:, c] for c, h in enumerate(header)}


def _read_fast(text: str, min_rows: int) -> dict[str, np.ndarray] | None:
    """The columns parsed by pyarrow's CSV reader (correctly rounded, ~15x faster than the
    csv module on 200 k rows) where pyarrow is installed and the file is plain: no comment
    line, distinct names, every value a finite number. None otherwise, and the careful reader
    then names the file, column and sample of whatever is wrong."""
    try:
        import pyarrow as pa
        from pyarrow import csv as pacsv
    except ImportError:  # pragma: no cover - pyarrow is a dependency
        return None
    if "#" in text:
        return None
    head = text.split("\n", 1)[0]
    names = [h.strip() for h in head.split(",")]
    if len(set(names)) != len(names) or not all(names):
        return None
    try:
        tb = pacsv.read_csv(
            pa.py_buffer(text.encode()),
            read_options=pacsv.ReadOptions(column_names=names, skip_rows=1),
            convert_options=pacsv.ConvertOptions(
                column_types={n: pa.float64() for n in names}, strings_can_be_null=False
            ),
        )
    except (pa.ArrowInvalid, pa.ArrowTypeError, ValueError):
        return None
    if tb.num_rows < min_rows or any(tb.column(n).null_count for n in names):
        return None
    out = {n: tb.column(n).to_numpy() for n in names}
    if not all(np.isfinite(v).all() for v in out.values()):
        return None
    return out


_LOAD_COLS = ("fx", "fy", "fz", "mx", "my", "mz")
#: largest plausible magnitude of a force [N] or moment [N·m] entering the program
MAX_WRENCH = 1e9
#: largest plausible PD gain (units of q)
MAX_GAIN = 1e12


def check_wrench(values, source: str, *, t=None) -> None:
    """InputError unless every force/moment component is finite with |value| < MAX_WRENCH.

    ``values`` is (6,) or (N, 6) [N, N·m]; the message names ``source``, the component and
    the sample (and time, with ``t``).
    """
    w = np.asarray(values, float).reshape(-1, 6)
    bad = ~np.isfinite(w) | (np.abs(w) >= MAX_WRENCH)
    if bad.any():
        k, c = (int(i[0]) for i in np.nonzero(bad))
        at = "" if w.shape[0] == 1 else f", sample {k}"
        if t is not None and w.shape[0] > 1:
            at += f" (t = {t[k]:.9g} s)"
        raise InputError(
            f"{source}: {_LOAD_COLS[c]}{at} = {w[k, c]:g}: forces and moments must be finite "
            f"with magnitude below {MAX_WRENCH:g} N, N·m"
        )


def read_load_csv(path, t: np.ndarray) -> np.ndarray:
    """A time-varying external wrench from CSV, linearly interpolated at the times ``t``.

    The file has columns ``t`` [s], ``fx, fy, fz`` [N] and ``mx, my, mz`` [N·m]: the wrench on the
    model's load body at its origin (the platform centre o), base-frame components. The
    trajectory's times must lie inside the file's time span: nothing is extrapolated.

    Returns
    -------
    ndarray (N, 6) [N, N·m]
    """
    return load_function(path, t[0], t[-1])(t)


def load_function(path, t_first: float, t_last: float):
    """The wrench of a load CSV (see :func:`read_load_csv`) as a function of time, for a
    trajectory running from ``t_first`` to ``t_last`` [s] (checked inside the file's span):
    ``f(t)`` -> (len(t), 6) [N, N·m], linear interpolation, so a block of times gives the rows
    of the whole. The file is read and checked once."""
    path = Path(path)
    data = read_columns(path, "load", min_rows=2)
    miss = [c for c in ("t", *_LOAD_COLS) if c not in data]
    if miss:
        raise InputError(f"{path}: missing columns {', '.join(miss)} (need t,fx,fy,fz,mx,my,mz)")
    tl = data["t"]
    validate_time(tl, str(path))
    if t_first < tl[0] - 1e-12 or t_last > tl[-1] + 1e-12:
        raise InputError(
            f"{path}: load covers t = {tl[0]:.6g}..{tl[-1]:.6g} s but the trajectory "
            f"runs {t_first:.6g}..{t_last:.6g} s (no extrapolation)"
        )
    check_wrench(np.column_stack([data[c] for c in _LOAD_COLS]), str(path), t=tl)
    cols = [data[c] for c in _LOAD_COLS]

    def wrench(t):
        return np.column_stack([np.interp(t, tl, c) for c in cols])

    return wrench


def read_gains(path) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """PD gains from a TOML file: ``kp = [a, b, c]`` and ``kv = [a, b, c]`` (units of q:
    N·m/rad, N·m/rad, N/m and N·m·s/rad, N·m·s/rad, N·s/m). Unknown keys are errors."""

    from pydantic import BaseModel, ConfigDict, Field, ValidationError

    class _Gains(BaseModel):
        model_config = ConfigDict(extra="forbid", allow_inf_nan=False)
        kp: list[float] = Field(min_length=3, max_length=3)
        kv: list[float] = Field(min_length=3, max_length=3)

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such gains file")
    from .._toml import read_toml

    data = read_toml(path)
    try:
        g = _Gains.model_validate(data)
    except ValidationError as exc:
        e = exc.errors()[0]
        where = ".".join(str(x) for x in e["loc"])
        raise InputError(f"{path}: field '{where}': {e['msg']}") from None
    check_gains(g.kp, g.kv, str(path))
    return tuple(g.kp), tuple(g.kv)


def check_gains(kp, kv, source: str) -> None:
    """InputError unless every gain is finite, >= 0 and below MAX_GAIN (names the field)."""
    for name, vals in (("kp", kp), ("kv", kv)):
        for i, v in enumerate(vals):
            if not np.isfinite(v) or v < 0 or v >= MAX_GAIN:
                raise InputError(
                    f"{source}: {name}[{i}] = {v:g}: gains must be finite, >= 0 and below "
                    f"{MAX_GAIN:g} (units of q)"
                )


def read_trajectory(
    path, model, *, check: bool = True, smooth_hz: float | None = None
) -> Trajectory:
    """Read a trajectory CSV: column ``t`` [s] and either the mechanism's coordinates q (e.g.
    ``alpha,beta,l4`` [rad, rad, m]) or its task coordinates (e.g. ``x,y,z`` of the platform
    centre [m]).

    Velocity and acceleration columns (``x_dot``, ``x_ddot``, ... or ``alpha_dot``, ...) are used
    when all of a kind are present; otherwise the positions are differentiated
    (:func:`pkmdyn.trajectory.derivatives`): by a quintic interpolating spline, refused when
    the positions' noise or rounding would make the accelerations wrong by more than about
    1 % or the path is under-sampled, or by a Savitzky-Golay filter with the -3 dB cutoff
    ``smooth_hz`` [Hz]. The method and its noise estimate are recorded in
    ``Trajectory.params["derivatives"]``. Lines starting with ``#`` are comments.

    Raises
    ------
    InputError
        Missing column, non-numeric, NaN or infinite value, repeated or decreasing time,
        positions too noisy to differentiate, under-sampled path.
    LimitError, SingularityError
        A sample violates a limit of the model (when ``check``).
    """
    if not isinstance(path, str | PathLike):
        raise InputError(
            f"read_trajectory: path must be a file path (str or Path), got {type(path).__name__}"
        )
    mech = mechanism_for(model)
    smooth_hz = real_number(smooth_hz, "smooth_hz", unit="Hz", none=True)
    check = flag(check, "check")
    path = Path(path)
    data = read_columns(path, "trajectory", min_rows=1)
    if "t" not in data:
        raise InputError(f"{path}: missing column 't' (columns: {', '.join(data)})")
    q_cols, p_cols = mech.coordinates, mech.task_coordinates
    if all(c in data for c in q_cols):
        names, kind = q_cols, "q"
    elif p_cols and all(c in data for c in p_cols):
        names, kind = p_cols, "p"
    else:
        units = ", ".join(mech.coordinate_units)
        alt = f"'{','.join(p_cols)}' or " if p_cols else ""
        raise InputError(
            f"{path}: missing columns: need {alt}'{','.join(q_cols)}' ({units}); "
            f"found {', '.join(data)}"
        )
    t = data["t"]
    validate_time(t, str(path))
    y = np.column_stack([data[c] for c in names])
    derivs = []
    for suffix in ("_dot", "_ddot"):
        cols = [c + suffix for c in names]
        have = [c for c in cols if c in data]
        if have and len(have) < len(cols):
            raise InputError(
                f"{path}: column(s) {', '.join(have)} without "
                f"{', '.join(c for c in cols if c not in data)}: give every '{suffix}' column "
                "or none (then the positions are differentiated)"
            )
        derivs.append(
            np.column_stack([data[c] for c in cols]) if all(c in data for c in cols) else None
        )
    params: dict = {"file": str(path), "columns": kind}
    units = mech.coordinate_units if kind == "q" else ("m",) * len(names)
    if smooth_hz is None and (derivs[0] is not None or derivs[1] is not None):
        params["derivative_columns"] = check_derivative_columns(
            t, y, {1: derivs[0], 2: derivs[1]}, source=str(path), names=names, units=units
        )
    elif derivs[0] is not None or derivs[1] is not None:
        raise InputError(
            f"{path}: --smooth replaces the file's derivative columns "
            f"({', '.join(c + s for s in ('_dot', '_ddot') for c in names if c + s in data)}); "
            "leave them out of the file, or do not smooth"
        )
    if check:  # limits on the positions first: a jump out of the workspace is not noise
        zero = np.zeros_like(y)
        q0 = mech.from_task(y, zero, zero)[0] if kind == "p" else y
        mech.check_limits(mech.inverse(q0), t, source=str(path))
    if derivs[0] is None or derivs[1] is None or smooth_hz is not None:
        d = derivatives(
            t, y, source=str(path), names=names, units=units, smooth_hz=smooth_hz, check=check
        )
        if smooth_hz is not None:
            y, derivs = d.y, [d.yd, d.ydd]
        else:
            derivs = [
                d.yd if derivs[0] is None else derivs[0],
                d.ydd if derivs[1] is None else derivs[1],
            ]
        params["derivatives"] = d.info
    else:
        params["derivatives"] = {"method": "columns of the file"}
    yd, ydd = derivs
    if kind == "p":
        q, qd, qdd = mech.from_task(y, yd, ydd)
    else:
        q, qd, qdd = y, yd, ydd
    traj = Trajectory(t, q, qd, qdd, name=str(path), params=params)
    if check:
        mech.check_path(q, qd, qdd, t, source=str(path))
    return traj


def read_measured_forces(path, t: np.ndarray, n_actuators: int) -> np.ndarray:
    """Measured actuator forces from CSV: columns ``t`` [s] and ``tau1..tauN`` [N], at the
    trajectory's times ``t`` (the same samples, to 1e-9 s: nothing is interpolated).

    Returns
    -------
    ndarray (N, n_actuators) [N]
    """
    path = Path(path)
    data = read_columns(path, "measured forces", min_rows=2)
    need = ["t"] + [f"tau{i + 1}" for i in range(n_actuators)]
    miss = [c for c in need if c not in data]
    if miss:
        raise InputError(f"{path}: missing columns {', '.join(miss)} (need {','.join(need)})")
    tm = data["t"]
    validate_time(tm, str(path))
    n = min(tm.size, t.size)
    off = np.flatnonzero(np.abs(tm[:n] - t[:n]) > 1e-9)
    if off.size:
        k = int(off[0])
        raise InputError(
            f"{path}: column 't' must hold the trajectory's {t.size} sample times: sample {k} "
            f"has t = {tm[k]:.9g} s, the trajectory {t[k]:.9g} s (the first {k} match)"
        )
    if tm.size != t.size:
        raise InputError(
            f"{path}: column 't' must hold the trajectory's {t.size} sample times: the first "
            f"{n} match, then the file has {tm.size - n if tm.size > n else 0} extra and "
            f"{t.size - n if t.size > n else 0} missing rows ({tm.size} rows for {t.size} samples)"
        )
    tau = np.column_stack([data[c] for c in need[1:]])
    if np.abs(tau).max() >= 1e9:
        k = int(np.argmax(np.abs(tau).max(axis=1) >= 1e9))
        raise InputError(f"{path}: sample {k}: force magnitude >= 1e9 N is not plausible")
    return tau
