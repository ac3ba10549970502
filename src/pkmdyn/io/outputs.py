"""Outputs as transactions: a run writes into a temporary folder beside its target and moves it
into place only when it completed, with ``manifest.json`` written last.

* :func:`output_folder` — the context manager every command writes through. The target
  folder is locked (an OS file lock, ``fcntl.flock``, on a lock file beside it: a second run
  into the same folder is refused; the OS drops the lock of a killed run, and the next run
  recovers it with a note), a symbolic link is followed to its folder, the run writes into
  ``.<name>.pkmdyn-tmp-<pid>`` beside that folder, and on success the old folder is moved
  aside, the new one moved in and the old one deleted. On an error or Ctrl-C the temporary
  folder is removed: the previous contents survive untouched and nothing of the new run is
  left. Files in the old folder that no pkmdyn run wrote (not listed in its ``manifest.json``,
  e.g. the user's own gains or load file) are carried over into the new folder, never deleted.
* :func:`locked_folder` — the same lock for a command that keeps partial results in place
  (``sweep``).
* :func:`atomic_write_text` — one file written to a temporary name and ``os.replace``-d.
* :func:`dumps_json` — JSON that never contains NaN or Infinity (names the offending key).
* :func:`available_memory`, :func:`check_memory` — refuse a run that cannot fit in memory.
"""

from __future__ import annotations

import errno
import json
import math
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import InputError, PkmdynError

__all__ = [
    "MANIFEST",
    "Interrupted",
    "Output",
    "OutputError",
    "atomic_write_text",
    "available_memory",
    "catch_interrupts",
    "check_memory",
    "dumps_json",
    "locked_folder",
    "output_folder",
    "raise_if_interrupted",
]

#: name of the file, written last, that lists every file of a run
MANIFEST = "manifest.json"
#: fraction of the available memory a run may plan to use
MEMORY_MARGIN = 0.8


class OutputError(PkmdynError):
    """An output folder or file cannot be written (exists as a file, in use, OS error)."""


class Interrupted(PkmdynError):
    """The run was interrupted (Ctrl-C, SIGTERM); nothing of it was written."""


def _os_message(exc: OSError) -> str:
    """'Not a directory: /a/b' from an OSError, without the errno prefix."""
    what = exc.strerror or str(exc)
    name = exc.filename
    return f"{what.lower()}: {name}" if name else what.lower()


def _check_target(target: Path) -> None:
    if target.exists() and not target.is_dir():
        raise OutputError(f"{target}: exists and is not a folder; give a folder to write into")
    try:
        here = Path.cwd().resolve()
    except OSError:
        return
    resolved = _resolve(Path(os.path.abspath(target)))
    if resolved == here or resolved in here.parents:
        raise OutputError(
            f"{target}: is the current folder or contains it; give a subfolder to write into"
        )
    if resolved.parent == resolved:
        raise OutputError(f"{target}: cannot write into the root folder")


@dataclass
class Output:
    """An output folder being written.

    Attributes
    ----------
    path : Path
        The temporary folder to write into (moved to ``target`` on success).
    target : Path
        The folder the user asked for.
    info : dict
        JSON-ready facts about the run recorded in ``manifest.json`` (command, options,
        trajectory smoothing, ...).
    """

    path: Path
    target: Path
    info: dict = field(default_factory=dict)

    def final(self, p) -> Path:
        """Where a file written at ``p`` (inside :attr:`path`) will be after the commit."""
        return self.target / Path(p).relative_to(self.path)


def _csv_rows(path: Path) -> int:
    """Data lines of a CSV file (lines after the header)."""
    n = 0
    with path.open("rb") as fh:
        while chunk := fh.read(1 << 20):
            n += chunk.count(b"\n")
    return max(n - 1, 0)


def _manifest(out: Output) -> dict:
    from .._version import __version__

    files = []
    for p in sorted(out.path.rglob("*")):
        rel = p.relative_to(out.path)
        if not p.is_file() or p.name == MANIFEST or any(x.startswith(".") for x in rel.parts):
            continue  # hidden: temporary files of a run in progress
        entry: dict = {"file": str(rel), "size_bytes": p.stat().st_size}
        if p.suffix == ".csv":
            entry["rows"] = _csv_rows(p)
        files.append(entry)
    return {
        "schema": "pkmdyn.manifest/1",
        "pkmdyn_version": __version__,
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "folder": str(out.target),
        "run": out.info,
        "files": files,
    }


def _listed(folder: Path) -> set[str] | None:
    """Files the manifest of an earlier run lists, or None without a readable manifest."""
    try:
        d = json.loads((folder / MANIFEST).read_text())
        return {str(f["file"]).split("/")[0] for f in d["files"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None


#: Ctrl-C and SIGTERM seen by the handler of :func:`catch_interrupts`, and that count when
#: the handler was set or :func:`raise_if_interrupted` last raised
_interrupts = 0
_base = 0


def _on_interrupt(signum, frame):
    global _interrupts
    _interrupts += 1
    raise KeyboardInterrupt


def _quiet_unraisable(unraisable) -> None:
    """An interrupt that landed in a finaliser or weakref callback is counted already (the
    run stops at its commit): no "Exception ignored" traceback for it."""
    if not isinstance(unraisable.exc_value, KeyboardInterrupt):
        sys.__unraisablehook__(unraisable)


def raise_if_interrupted() -> None:
    """KeyboardInterrupt if an interrupt was counted by :func:`catch_interrupts`' handler
    and swallowed (see there): long runs call this at each progress step, so such a run
    stops there instead of at its commit. A no-op without the handler (the library)."""
    global _base
    if _interrupts > _base:
        _base = _interrupts
        raise KeyboardInterrupt


def catch_interrupts() -> None:
    """Make Ctrl-C and SIGTERM raise KeyboardInterrupt and be counted (main thread; the CLI).

    Python swallows an exception raised while a finaliser or weakref callback runs (it only
    prints it), so an interrupt arriving there would let the run finish and commit; counted,
    it makes :func:`output_folder` discard the run at its commit instead, and
    :func:`raise_if_interrupted` stop it at its next progress step."""
    global _base
    _base = _interrupts
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _on_interrupt)
    sys.unraisablehook = _quiet_unraisable


@contextmanager
def _no_sigint() -> Iterator[None]:
    """Ignore Ctrl-C for the few renames of a commit (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def _commit(out: Output, real: Path, aside: Path) -> None:
    """Move the finished temporary folder to ``real`` (the resolved target); the old folder's
    files that no pkmdyn run wrote are carried over into the new one."""
    (out.path / MANIFEST).write_text(dumps_json(_manifest(out), "manifest.json") + "\n")
    with _no_sigint():
        had_old = real.is_dir()
        if had_old:
            os.rename(real, aside)
        try:
            os.rename(out.path, real)
        except OSError:
            if had_old:
                os.rename(aside, real)
            raise
        if had_old:
            listed = _listed(aside) or set()
            for p in aside.iterdir():
                if p.name == MANIFEST or p.name in listed or (real / p.name).exists():
                    continue
                os.rename(p, real / p.name)  # the user's own files stay
    if had_old:
        shutil.rmtree(aside, ignore_errors=True)


def _recover(parent: Path, name: str, target: Path) -> None:
    """Clean up after a run that was killed (SIGKILL, power loss); called with the lock held,
    so every temporary or old folder of another process is left over from a run that is gone."""
    mine = str(os.getpid())
    for p in parent.glob(f".{name}.pkmdyn-*-*"):
        kind, _, pid = p.name[len(name) + 9 :].partition("-")
        if not pid.isdigit() or pid == mine or p.is_symlink():
            continue
        if kind == "tmp":
            shutil.rmtree(p, ignore_errors=True)
        elif kind == "old" and p.is_dir() and not target.exists():
            os.rename(p, target)  # killed between the two renames: put the old folder back


def _resolve(target: Path) -> Path:
    """The real folder behind ``target`` (symbolic links followed, also a dangling one)."""
    try:
        return Path(os.path.realpath(target, strict=False))
    except (OSError, RuntimeError) as exc:
        raise OutputError(f"{target}: cannot resolve the symbolic link: {exc}") from None


try:
    import fcntl
except ImportError:  # not POSIX (Windows): an exclusive lock file, see _lock
    fcntl = None


def _holder(text: str) -> str:
    """'pid 123, started 2024-05-01 10:00:00' from a lock file's text."""
    parts = text.split()
    if not parts:
        return "unknown pid"
    who = f"pid {parts[0]}"
    if len(parts) > 1 and parts[1].replace(".", "", 1).isdigit():
        when = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(float(parts[1])))
        who += f", locked {when}"
    return who


def _lock_text() -> bytes:
    return f"{os.getpid()} {time.time():.0f}\n".encode()


def _in_use(target: Path, lock: Path, holder: str) -> OutputError:
    return OutputError(
        f"{target}: in use by another pkmdyn run ({holder}, lock file {lock}); "
        "wait for it to finish or choose another --out"
    )


def _lock(lock: Path, target: Path) -> int | None:
    """Take the folder's lock; the open lock file's descriptor (POSIX) or None.

    On POSIX the lock is an ``fcntl.flock`` on ``lock``: the OS releases it when the process
    ends in any way (SIGKILL, crash), so a lock file whose flock can be taken is stale and is
    recovered with a one-line note on stderr. Without fcntl the lock file is created
    exclusively and holds the pid; a left-over one is refused with its path to delete.
    """
    if fcntl is None:
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                text = lock.read_text()
            except OSError:
                text = ""
            raise OutputError(
                f"{target}: in use by another pkmdyn run ({_holder(text)}); if no run is "
                f"using it (e.g. one was killed), delete the lock file {lock}"
            ) from None
        os.write(fd, _lock_text())
        os.close(fd)
        return None
    for _ in range(10):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            text = os.read(fd, 200).decode(errors="replace")
            os.close(fd)
            raise _in_use(target, lock, _holder(text)) from None
        except OSError:
            os.close(fd)
            raise
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # the holder removed the file between our open and flock: again
            os.close(fd)
            continue
        old = os.read(fd, 200).decode(errors="replace").strip()
        if old:
            sys.stderr.write(
                f"note: recovered the stale lock of a pkmdyn run that is gone ({_holder(old)}): "
                f"{lock}\n"
            )
        os.lseek(fd, 0, os.SEEK_SET)
        os.ftruncate(fd, 0)
        os.write(fd, _lock_text())
        return fd
    raise OutputError(f"{target}: cannot take the lock file {lock}")


def _unlock(lock: Path, fd: int | None) -> None:
    try:
        lock.unlink(missing_ok=True)
    except OSError:
        pass
    if fd is not None:
        os.close(fd)


def _paths(path) -> tuple[Path, Path, Path, list[Path]]:
    """(absolute target as given, resolved real folder, lock file, parents created)."""
    target = Path(path)
    _check_target(target)
    target = Path(os.path.abspath(target))
    real = _resolve(target)
    if real.exists() and not real.is_dir():
        raise OutputError(f"{target}: exists and is not a folder; give a folder to write into")
    if real.parent == real:
        raise OutputError(f"{target}: cannot write into the root folder")
    lock = real.parent / f".{real.name}.pkmdyn-lock"
    created: list[Path] = []
    try:
        missing = [p for p in (real.parent, *real.parent.parents) if not p.exists()]
        for p in reversed(missing):
            p.mkdir()
            created.append(p)
    except OSError as exc:
        _remove_created(created)
        raise OutputError(f"cannot write to {target}: {_os_message(exc)}") from None
    return target, real, lock, created


@contextmanager
def locked_folder(path) -> Iterator[Path]:
    """Hold the lock of the output folder ``path`` (the same lock :func:`output_folder` takes)
    and yield the resolved folder (created if missing). For a command that keeps its partial
    results in place between runs (``sweep``); a second run into the folder is refused.

    Raises
    ------
    OutputError
        ``path`` is a file, in use by another run, or cannot be created or locked.
    """
    target, real, lock, created = _paths(path)
    try:
        fd = _lock(lock, target)
    except OSError as exc:
        _remove_created(created)
        raise OutputError(f"cannot write to {target}: {_os_message(exc)}") from None
    try:
        try:
            real.mkdir(exist_ok=True)
        except OSError as exc:
            raise OutputError(f"cannot write to {target}: {_os_message(exc)}") from None
        yield real
    finally:
        _unlock(lock, fd)


@contextmanager
def output_folder(path, *, info: dict | None = None) -> Iterator[Output]:
    """Write a run's files transactionally into the folder ``path``.

    Yields an :class:`Output`; write every file into ``out.path``. On a normal exit
    ``manifest.json`` (every file with its size in bytes and, for CSV, its data-row count,
    plus ``out.info``) is written last and the folder is moved into place, replacing the
    previous run's files. On any exception the new files are removed and the previous contents
    are left as they were. A symbolic link ``path`` is written through: the folder it points to
    is replaced (its temporary folder lies beside that folder), the link stays.

    Raises
    ------
    OutputError
        ``path`` is a file, the current folder, in use by another run, or an OS error
        (permission, not a directory, disk full, name too long) prevents writing.
    Interrupted
        Ctrl-C (KeyboardInterrupt) during the run; nothing was written.
    """
    target, real, lock, created = _paths(path)
    parent, name = real.parent, real.name
    tmp = parent / f".{name}.pkmdyn-tmp-{os.getpid()}"
    aside = parent / f".{name}.pkmdyn-old-{os.getpid()}"
    try:
        fd = _lock(lock, target)
    except OSError as exc:
        _remove_created(created)
        raise OutputError(f"cannot write to {target}: {_os_message(exc)}") from None
    seen = _interrupts
    try:
        _recover(parent, name, real)
        tmp.mkdir()
        out = Output(tmp, target, dict(info or {}))
        yield out
        if _interrupts != seen:  # an interrupt Python swallowed (see catch_interrupts)
            raise KeyboardInterrupt
        _commit(out, real, aside)
    except KeyboardInterrupt:
        _discard(tmp, created, real)
        raise Interrupted(f"interrupted: nothing written to {target}") from None
    except OSError as exc:
        _discard(tmp, created, real)
        raise OutputError(f"cannot write {target}: {_os_reason(exc)}; nothing written") from None
    except BaseException:
        _discard(tmp, created, real)
        raise
    finally:
        _unlock(lock, fd)


def _os_reason(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "disk full (no space left on device)"
    return _os_message(exc)


def _remove_created(created: list[Path]) -> None:
    for p in reversed(created):  # innermost first
        try:
            p.rmdir()
        except OSError:
            break


def _discard(tmp: Path, created: list[Path], target: Path) -> None:
    shutil.rmtree(tmp, ignore_errors=True)
    if not target.exists():
        _remove_created(created)


def atomic_write_text(path, text: str) -> Path:
    """Write ``text`` to ``path`` through a temporary file in the same folder and
    ``os.replace`` (readers see the old file or the whole new one, never a part).

    Raises OutputError for a folder or a non-regular file at ``path`` and for OS errors.
    """
    path = Path(path)
    if path.exists() and not path.is_file():
        raise OutputError(f"{path}: exists and is not a regular file")
    for a in path.parents:
        if a.exists():
            if not a.is_dir():
                raise OutputError(f"cannot write {path}: not a directory: {a}")
            break
    tmp = path.with_name(f".{path.name}.pkmdyn-tmp-{os.getpid()}")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp.write_text(text)
        os.replace(tmp, path)
    except KeyboardInterrupt:
        tmp.unlink(missing_ok=True)
        raise Interrupted(f"interrupted: nothing written to {path}") from None
    except OSError as exc:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass
        raise OutputError(f"cannot write {path}: {_os_message(exc)}") from None
    return path


def _non_finite(obj, where: str = "") -> str | None:
    if isinstance(obj, float):
        return None if math.isfinite(obj) else f"{where or 'value'} = {obj}"
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = _non_finite(v, f"{where}.{k}" if where else str(k))
            if hit:
                return hit
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            hit = _non_finite(v, f"{where}[{i}]")
            if hit:
                return hit
    return None


def dumps_json(obj, what: str = "output") -> str:
    """``json.dumps(obj, indent=2, allow_nan=False)``; a NaN or infinite number is an
    OutputError naming the key (e.g. ``summary.json: max_drive_force_N.friction = inf``)."""
    try:
        return json.dumps(obj, indent=2, allow_nan=False)
    except ValueError:
        hit = _non_finite(obj) or "a value"
        raise OutputError(
            f"{what}: {hit} is not finite (check the inputs: model fields, load, trajectory)"
        ) from None


def available_memory() -> int | None:
    """Bytes of memory available to a new run (``MemAvailable`` of /proc/meminfo, else
    ``os.sysconf``), or None when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def check_memory(need_bytes: float, what: str, *, hint: str) -> None:
    """InputError when ``need_bytes`` exceeds MEMORY_MARGIN of the available memory.

    ``what`` names the request (e.g. 'dynamics of 1000001 samples'), ``hint`` says what to do.
    """
    avail = available_memory()
    if avail is None or need_bytes <= MEMORY_MARGIN * avail:
        return
    raise InputError(
        f"{what} needs about {_gb(need_bytes)} of memory but {_gb(avail)} are available; {hint}"
    )
