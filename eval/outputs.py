"""The comparison's output folder: its file names, and writing it as one set.

Layout of ``--out DIR`` (every file written with :func:`eval.io.atomic_write`):

- ``results.json``: ``{"rows": [...], "meta": {...}}``, one row per run in plan order (the fields
  of :func:`eval.runner.row_fields`);
- ``results.csv``: the same rows flat, one line per run, the ``--set`` overrides as columns
  (``pandas.read_csv("results.csv")`` reads it with no glue);
- ``table.md``: :func:`eval.table.format_table`;
- ``traces/<track>_<speed>kph_<controller>[_model<m>]_seed<k>.csv.gz``: one run's :data:`eval.runner.TRACE_COLUMNS`
  per control cycle, gzip-compressed CSV (``pandas.read_csv(path, comment="#")`` and
  :func:`eval.io.read_trace` read it); ``traces/<track>_reference.csv``: the reference path;
- ``figures/``: :func:`eval.figures.write_figures`.

A comparison writes into a hidden staging folder beside ``DIR`` and swaps it into place at the end
(:class:`OutputFolder`), so a reader never sees old and new files mixed, nor a half-written set:
an interrupted comparison leaves the previous ``DIR`` as it was.
"""
from __future__ import annotations

import math
import os
import re
import shutil
from pathlib import Path
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

from eval.io import (check_writable_folder, process_alive, read_json, remove_stale_temporaries, write_csv, write_json,
                     write_rows_csv, write_text)

#: The file whose presence marks a folder as a comparison's (so it may be replaced as a whole).
MARKER = "results.json"
#: What a comparison's folder holds (``check_out_dir`` replaces only a folder that holds nothing else).
OUTPUT_NAMES = frozenset({MARKER, "results.csv", "table.md", "traces", "figures"})
#: The keys a marker file's JSON object has (a comparison's results.json, a sweep report's sweep.json).
MARKER_KEYS = {MARKER: ("rows", "meta"), "sweep.json": ("format", "grid")}
#: What the folders of an output hold: file-name endings.
SUBFOLDER_FILES = {"traces": (".csv.gz", ".csv"), "figures": (".png",)}
#: Files a desktop's file browser writes into any folder it shows (macOS Finder, Windows Explorer):
#: they do not make an output folder a user's, and go with it when it is replaced.
OS_METADATA = frozenset({".DS_Store", "Thumbs.db", "desktop.ini"})


def _metadata(p: Path) -> bool:
    """A file browser's file: a name of :data:`OS_METADATA` (any case) or macOS's ``._`` AppleDouble
    files, a plain file (not a link or a folder)."""
    named = p.name.lower() in {n.lower() for n in OS_METADATA} or p.name.startswith("._")
    return named and p.is_file() and not p.is_symlink()


def _of_its_kind(p: Path) -> bool:
    """Whether an output's entry ``p`` is what the command writes there: a real folder for a
    :data:`SUBFOLDER_FILES` name, a plain file (or a link, which is removed, not followed) for the
    others. A folder of a user's files named ``results.csv`` would go with the output."""
    if p.name in SUBFOLDER_FILES:
        return p.is_dir() and not p.is_symlink()
    return p.is_symlink() or p.is_file()


def slug(text: str) -> str:
    """``text`` as a file-name part: runs of other characters than ``A-Za-z0-9._-`` become ``-``."""
    return re.sub(r"[^A-Za-z0-9._-]+", "-", str(text)).strip("-") or "track"


def speed_tag(speed_kph: float) -> str:
    """``12.5`` -> ``"12p5"``."""
    return f"{speed_kph:g}".replace(".", "p")


def trace_name(track_label: str, speed_kph: float, controller: str, seed: int,
               model_seed: Optional[int] = None) -> str:
    """The ``traces/``-relative file name of one run's trace."""
    model = "" if model_seed is None else f"_model{int(model_seed)}"
    return f"{slug(track_label)}_{speed_tag(speed_kph)}kph_{slug(controller)}{model}_seed{int(seed)}.csv.gz"


def reference_name(track_label: str) -> str:
    """The ``traces/``-relative file name of a track's reference path."""
    return f"{slug(track_label)}_reference.csv"


def check_out_dir(out: Union[str, os.PathLike], marker: str = MARKER, what: str = "a comparison's",
                  names: Optional[frozenset] = OUTPUT_NAMES) -> Path:
    """``out`` as a :class:`Path` if a comparison may write it; ``ValueError`` saying why not.

    It may be a new folder (whose parent is, or can be made, a writable folder), an empty folder or
    a previous output, which is replaced as a whole: it holds ``marker`` (default ``results.json``,
    a comparison's), a JSON object with the :data:`MARKER_KEYS` of its name, and nothing but the
    entries in ``names`` (None: anything), whose :data:`SUBFOLDER_FILES` hold only their kind of file
    (a file browser's :data:`OS_METADATA` files aside, anywhere: a folder of only those is empty).
    ``what`` names such an output in the message. The working folder, or a folder that holds it,
    is refused: it cannot be swapped out from under the process.
    """
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {str(out)!r} exists and is not a folder")
    resolved, cwd = out.resolve(), Path.cwd().resolve()
    if cwd == resolved or resolved in cwd.parents:
        raise ValueError(f"--out {str(out)!r} is (or holds) the working folder, which the output replaces as a "
                         f"whole; choose a new folder")
    if out.is_dir() and any(not _metadata(p) for p in out.iterdir()):
        if not (out / marker).is_file():
            raise ValueError(f"--out {str(out)!r} holds files that are not {what} outputs "
                             f"(no {marker}); choose a new or empty folder")
        others = sorted(p.name + ("/" if p.is_dir() else "") for p in out.iterdir()
                        if names is not None and not _metadata(p) and not (p.name in names and _of_its_kind(p)))
        for sub, endings in SUBFOLDER_FILES.items():  # a user's file dropped into traces/ or figures/
            if names is not None and sub in names and (out / sub).is_dir():
                others += sorted(f"{sub}/{p.name}" for p in (out / sub).iterdir()
                                 if not (p.is_file() and p.name.endswith(endings)) and not _metadata(p))
        if others:
            raise ValueError(f"--out {str(out)!r} holds {', '.join(map(repr, others[:5]))}"
                             f"{' and more' if len(others) > 5 else ''}, which {what} outputs do not; it would be "
                             f"deleted with the folder: choose a new or empty folder")
        try:
            doc = read_json(out / marker)
        except (OSError, ValueError) as exc:
            raise ValueError(f"--out {str(out)!r}: its {marker} is not {what} ({exc}); choose a new or empty "
                             f"folder") from None
        keys = MARKER_KEYS.get(marker, ())
        if not isinstance(doc, dict) or not all(k in doc for k in keys):
            raise ValueError(f"--out {str(out)!r}: its {marker} is not {what} (not a JSON object with "
                             f"{', '.join(map(repr, keys)) or 'keys'}); choose a new or empty folder")
    check_writable_folder(out.resolve().parent, "--out", out)  # the output is staged beside it
    return out


def check_results(doc: Any, path: Path, need: Optional[Sequence[str]] = None) -> Dict[str, Any]:
    """``doc`` if it has the shape of a comparison's ``results.json``, else ``ValueError`` naming what
    it lacks: a ``rows`` list of at least one row, each a dict with the fields ``need`` (default: the
    run's fields and every metric; a metric is a finite number or None, a model seed an integer or
    None, a trace a relative path), and a ``meta`` dict whose lists are lists."""
    from eval import metrics
    from eval.runner import RUN_FIELDS

    where = f"{os.fspath(path)!r} is not a comparison's results"
    if not isinstance(doc, dict) or not isinstance(doc.get("rows"), list) or not doc["rows"]:
        raise ValueError(f"{where} (no 'rows' list with a row)")
    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f"{where} ('meta' is not a dict)")
    for name in ("tracks", "speeds_kph", "controllers", "seeds"):
        if not isinstance(meta.get(name, []), list):
            raise ValueError(f"{where} (meta {name!r} is not a list)")
    if not isinstance(meta.get("model_seeds", {}), dict):
        raise ValueError(f"{where} (meta 'model_seeds' is not a dict)")
    need = (*RUN_FIELDS, *metrics.METRIC_NAMES) if need is None else tuple(need)
    for i, row in enumerate(doc["rows"]):
        lacks = [k for k in need if k not in row] if isinstance(row, dict) else ["every field"]
        if lacks:
            raise ValueError(f"{where} (row {i} lacks {', '.join(lacks)})")
        for k in (k for k in metrics.METRIC_NAMES if k in row):  # a run's figure, or None where it has none
            v = row[k]
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)):
                raise ValueError(f"{where} (row {i}: {k} is {v!r}, not a finite number or null)")
        if not (isinstance(row["speed_kph"], (int, float)) and not isinstance(row["speed_kph"], bool)):
            raise ValueError(f"{where} (row {i}: speed_kph is {row['speed_kph']!r}, not a number)")
        if row.get("model_seed") is not None and (isinstance(row["model_seed"], bool) or not isinstance(row["model_seed"], int)):
            raise ValueError(f"{where} (row {i}: model_seed is {row['model_seed']!r}, not an integer or null)")
        trace = row.get("trace")  # relative to its folder (a merged folder's reach into the folders it merged)
        if trace is not None and (not isinstance(trace, str) or Path(trace).is_absolute()):
            raise ValueError(f"{where} (row {i}: trace {trace!r} is not a path relative to its folder)")
    return doc


class OutputFolder:
    """A staging folder beside ``out`` that replaces ``out`` as a whole on :meth:`commit`.

    Use as a context manager: on an exception the staging folder is removed and ``out`` is left
    as it was. ``marker``, ``what`` and ``names`` are those of :func:`check_out_dir`. Stale staging folders of processes that no longer run are removed on entry.
    """

    def __init__(self, out: Union[str, os.PathLike], marker: str = MARKER, what: str = "a comparison's",
                 names: Optional[frozenset] = OUTPUT_NAMES) -> None:
        self.out = check_out_dir(out, marker, what, names)
        self.parent = self.out.resolve().parent
        self.staging = self.parent / f".{self.out.name}.staging-{os.getpid()}"

    def __enter__(self) -> "OutputFolder":
        self.parent.mkdir(parents=True, exist_ok=True)
        self._remove_stale()
        if self.staging.exists():
            shutil.rmtree(self.staging)
        self.staging.mkdir()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is not None:
            shutil.rmtree(self.staging, ignore_errors=True)

    def path(self, relative: str) -> Path:
        """Where ``relative`` is written now (inside the staging folder)."""
        return self.staging / relative

    def commit(self) -> Path:
        """Swap the staging folder into place as ``out``; returns ``out``."""
        old = self.parent / f".{self.out.name}.old-{os.getpid()}"
        if self.out.exists():
            os.replace(self.out, old)
        os.replace(self.staging, self.out)
        if old.exists():
            shutil.rmtree(old, ignore_errors=True)
        return self.out

    def _remove_stale(self) -> None:
        pattern = re.compile(rf"^\.{re.escape(self.out.name)}\.(staging|old)-(\d+)$")
        for p in self.parent.glob(f".{self.out.name}.*"):
            m = pattern.match(p.name)
            if m and int(m.group(2)) != os.getpid() and not process_alive(int(m.group(2))):
                shutil.rmtree(p, ignore_errors=True)
        remove_stale_temporaries(self.parent)


def write_trace(folder: OutputFolder, name: str, trace: Mapping[str, Any], comment: str) -> None:
    write_csv(folder.path(f"traces/{name}"), trace, comment=comment)


def write_results(folder: OutputFolder, rows: Sequence[Mapping[str, Any]], meta: Mapping[str, Any],
                  fields: Sequence[str], override_keys: Sequence[str], table: str) -> None:
    """results.json, results.csv (the overrides as columns after the run fields) and table.md."""
    write_json(folder.path("results.json"), {"rows": list(rows), "meta": dict(meta)})
    overrides = dict(meta.get("overrides") or {})
    flat: List[Dict[str, Any]] = [{**{k: overrides.get(k) for k in override_keys}, **r} for r in rows]
    run_fields = [f for f in fields if f in ("controller", "model_seed", "track", "speed_kph", "seed")]
    columns = run_fields + list(override_keys) + [f for f in fields if f not in run_fields]
    write_rows_csv(folder.path("results.csv"), flat, columns)
    write_text(folder.path("table.md"), table)


def write_reference(folder: OutputFolder, track_label: str, reference: Mapping[str, Any], seed: int) -> None:
    write_csv(folder.path(f"traces/{reference_name(track_label)}"), reference,
              comment=f"reference path of {track_label} (seed {seed})")
