"""Files: the one atomic writer, and the CSV / JSON formats the comparison and training write.

:func:`atomic_write` is the only way the project writes a file: the content goes to a hidden
temporary file in the target's folder (``.<name>.<pid>.<random>.tmp``), which is flushed and
``fsync``-ed, then renamed onto the target with ``os.replace`` (atomic on POSIX), and the folder is
``fsync``-ed so the rename survives a crash. A reader therefore sees the old file or the new one,
never a partial one. The new file gets mode ``0o666`` less the process umask, the mode ``open()``
would give it (``mkstemp``'s private ``0o600`` is not kept). A writer killed before the rename
leaves its temporary file behind; :func:`remove_stale_temporaries` (called by every writer of a
folder) deletes those whose process is gone.
"""
from __future__ import annotations

import csv
import functools
import gzip
import io
import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any, Callable, Dict, IO, Iterable, List, Mapping, Sequence, Union

import numpy as np

PathLike = Union[str, os.PathLike]

_TEMP = re.compile(r"^\..+\.(\d+)\.[A-Za-z0-9_]+\.tmp$")


@functools.lru_cache(maxsize=None)
def file_mode() -> int:
    """0o666 less the process umask: the mode ``open()`` gives a new file."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def check_writable_folder(folder: PathLike, option: str, shown: PathLike | None = None) -> None:
    """``ValueError`` naming ``option`` and ``shown`` (default ``folder``) unless a file can be written
    in ``folder``, or, if it does not exist yet, in its nearest existing ancestor (where it would be
    made). The check writes and deletes one temporary file there, because permission bits do not tell
    (``/proc`` looks writable to root)."""
    folder = Path(folder)
    shown = folder if shown is None else shown
    probe = folder.resolve()
    while not probe.exists():
        probe = probe.parent
    try:
        if not probe.is_dir():
            raise NotADirectoryError(str(probe))
        with tempfile.TemporaryFile(dir=probe):
            pass
    except OSError as exc:
        raise ValueError(f"{option} {str(shown)!r}: {str(probe)!r} is not a writable folder "
                         f"({type(exc).__name__})") from None


def _fsync_dir(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def atomic_write(path: PathLike, write: Callable[[IO], Any], binary: bool = False) -> Path:
    """Write ``path`` atomically: ``write(fh)`` fills a temporary file, which is fsynced and renamed.

    Args:
        path: the target file; its folder is created if needed.
        write: called with the open temporary file (text, or binary if ``binary``).
        binary: open the temporary file in binary mode.

    Returns:
        ``path`` as a :class:`Path`. On any error (or interruption) the temporary file is removed
        and ``path`` is left as it was.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, file_mode())
        with os.fdopen(fd, "wb" if binary else "w", **({} if binary else {"encoding": "utf-8"})) as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    _fsync_dir(path.parent)
    return path


def process_alive(pid: int) -> bool:
    """Whether a process with id ``pid`` runs (on this machine)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - someone else's process
        return True
    return True


def remove_stale_temporaries(folder: PathLike, recursive: bool = False) -> List[Path]:
    """Delete the temporary files that killed :func:`atomic_write` calls left in ``folder``.

    Only files named as :func:`atomic_write` names them, whose writing process no longer runs, are
    removed. Returns the removed paths.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for p in (folder.rglob(".*.tmp") if recursive else folder.glob(".*.tmp")):
        m = _TEMP.match(p.name)
        if m and int(m.group(1)) != os.getpid() and not process_alive(int(m.group(1))):
            try:
                p.unlink()
                removed.append(p)
            except FileNotFoundError:  # pragma: no cover - removed meanwhile
                pass
    return removed


# --------------------------------------------------------------------------------------------------
# formats
# --------------------------------------------------------------------------------------------------
def json_safe(value: Any) -> Any:
    """``value`` with non-finite floats as ``None`` (JSON has no NaN) and tuples as lists."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    return value


def write_json(path: PathLike, payload: Any) -> Path:
    """Write ``payload`` as indented JSON (NaN as null), atomically."""
    text = json.dumps(json_safe(payload), indent=2, default=str) + "\n"
    return atomic_write(path, lambda fh: fh.write(text))


#: The largest JSON file read back (bytes): a comparison's results, a sweep's run, a cached bound.
#: A larger file is refused unread, so that no file makes a load take unbounded time or memory.
MAX_JSON_BYTES = 256 * 1024 * 1024


def read_json(path: PathLike) -> Any:
    """The JSON document at ``path``; ``ValueError`` naming the file if it cannot be read, is over
    :data:`MAX_JSON_BYTES` or is not JSON (a missing file: ``FileNotFoundError``, an ``OSError``)."""
    path = Path(path)
    with open(path, "rb") as fh:
        if os.fstat(fh.fileno()).st_size > MAX_JSON_BYTES:
            raise ValueError(f"{os.fspath(path)!r} is over {MAX_JSON_BYTES:,} bytes (MAX_JSON_BYTES)")
        data = fh.read(MAX_JSON_BYTES + 1)
    if len(data) > MAX_JSON_BYTES:  # a file that grew, or one whose size the OS does not give
        raise ValueError(f"{os.fspath(path)!r} is over {MAX_JSON_BYTES:,} bytes (MAX_JSON_BYTES)")
    try:
        return json.loads(data)
    except ValueError as exc:  # UnicodeDecodeError included
        raise ValueError(f"{os.fspath(path)!r} is not JSON: {exc}") from None
    except RecursionError:
        raise ValueError(f"{os.fspath(path)!r} is not JSON this reader takes: nested too deeply") from None


def write_text(path: PathLike, text: str) -> Path:
    """Write ``text``, atomically."""
    return atomic_write(path, lambda fh: fh.write(text))


def write_csv(path: PathLike, columns: Mapping[str, np.ndarray], comment: str = "") -> Path:
    """Atomically write equal-length numeric columns as CSV: an optional ``# comment`` line, a header
    line, then the rows (12 significant digits, ``nan`` where a value does not exist). A ``.gz``
    path is gzip-compressed with no time stamp in its header (the same data gives the same bytes)."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], dtype=float) for n in names])

    def write(fh) -> None:
        if comment:
            fh.write(f"# {comment}\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.12g")

    path = Path(path)
    if path.suffix != ".gz":
        return atomic_write(path, write)

    def write_gz(raw) -> None:
        with gzip.GzipFile(fileobj=raw, mode="wb", compresslevel=5, mtime=0, filename="") as gz:
            with io.TextIOWrapper(gz, encoding="ascii", newline="\n") as text:
                write(text)

    return atomic_write(path, write_gz, binary=True)


#: The most characters :func:`read_trace` reads (after decompression): a trace of a 2,000,000-step
#: run is well under it, and no file, a compressed one included, can make the read unbounded.
MAX_TRACE_CHARS = 1 << 30


def read_trace(path: PathLike) -> Dict[str, np.ndarray]:
    """Columns of a CSV written by :func:`write_csv`, plain or ``.gz`` (``#`` lines skipped);
    ``ValueError`` naming the file if it is over :data:`MAX_TRACE_CHARS` or has no header."""
    with (gzip.open(path, "rt") if str(path).endswith(".gz") else open(path)) as fh:
        text = fh.read(MAX_TRACE_CHARS + 1)
    if len(text) > MAX_TRACE_CHARS:
        raise ValueError(f"trace {os.fspath(path)!r} is over {MAX_TRACE_CHARS:,} characters (MAX_TRACE_CHARS)")
    lines = [ln for ln in io.StringIO(text) if not ln.startswith("#")]
    if not lines:
        raise ValueError(f"trace {os.fspath(path)!r} has no header line")
    names = lines[0].strip().split(",")
    data = np.loadtxt(lines[1:], delimiter=",", ndmin=2)
    return {n: data[:, i] for i, n in enumerate(names)}


def _cell(value: Any) -> Any:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(json_safe(value))
    if isinstance(value, float):
        return repr(value)  # shortest round-trip text
    return value


def write_rows_csv(path: PathLike, rows: Sequence[Mapping[str, Any]], columns: Iterable[str]) -> Path:
    """Write ``rows`` as a flat CSV with ``columns`` (missing and non-finite values empty; lists as
    JSON text), atomically. ``pandas.read_csv`` reads it as it is."""
    columns = list(columns)

    def write(fh) -> None:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(columns)
        for row in rows:
            w.writerow([_cell(row.get(c)) for c in columns])

    return atomic_write(path, write)
