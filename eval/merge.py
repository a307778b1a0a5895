"""``python -m eval merge DIR ... --out DIR``: one comparison from several run on the same env config.

Comparisons of different controllers (run one after another, or on different machines, as their
models became ready) become one ``results.json`` / ``results.csv`` / ``table.md``, as if one
``eval compare`` had run them all: the runs of a result are those of the command that made it, so
rows are only gathered, never recomputed. Refused (exit 2): a folder that is not a comparison's
output, comparisons of different env configs, and two rows for the same run that differ. Each row's
``trace`` keeps pointing into its own folder.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple

from eval import io, outputs
from eval.runner import row_fields
from eval.table import format_table

_RUN_KEY = ("controller", "model_seed", "track", "speed_kph", "seed")


def merge(folders: Sequence[os.PathLike], out: os.PathLike) -> List[Dict[str, Any]]:
    """Merge the comparisons in ``folders`` into ``out`` (written as a set); returns the rows."""
    if not folders:
        raise ValueError("no comparison folders given")
    outputs.check_out_dir(out)
    target = Path(out).resolve()
    for folder in folders:
        source = Path(folder).resolve()
        if source == target or target in source.parents:
            raise ValueError(f"--out {os.fspath(out)!r} is (or holds) the folder {os.fspath(folder)!r} being merged, "
                             f"which the output would replace; choose another folder")
    rows: List[Dict[str, Any]] = []
    seen: Dict[Tuple, Dict[str, Any]] = {}
    meta: Dict[str, Any] = {}
    for folder in folders:
        path = Path(folder) / "results.json"
        if not path.is_file():
            raise ValueError(f"{os.fspath(folder)!r} is not a comparison's output (no results.json)")
        doc = outputs.check_results(io.read_json(path), path)
        m = doc.get("meta", {})
        if not meta:
            meta = {**m, "merged_from": []}
        elif m.get("overrides") != meta.get("overrides") or m.get("env_id") != meta.get("env_id"):
            raise ValueError(f"{os.fspath(folder)!r} ran with env config {m.get('overrides')}, the first folder with "
                             f"{meta.get('overrides')}: only comparisons of the same env config merge")
        meta["merged_from"].append(os.fspath(folder))
        for name in ("tracks", "speeds_kph", "controllers", "seeds"):
            meta[name] = list(dict.fromkeys([*meta.get(name, []), *m.get(name, [])]))
        meta["model_seeds"] = {**meta.get("model_seeds", {}), **m.get("model_seeds", {})}
        for row in doc["rows"]:
            key = tuple(row.get(k) for k in _RUN_KEY)
            if key in seen:
                if {k: v for k, v in seen[key].items() if k != "trace"} != {k: v for k, v in row.items() if k != "trace"}:
                    raise ValueError(f"two different rows for the run {dict(zip(_RUN_KEY, key))}")
                continue
            row = dict(row)
            if row.get("trace"):
                row["trace"] = os.path.relpath(Path(folder) / row["trace"], Path(out).resolve().parent / Path(out).name)
            seen[key] = row
            rows.append(row)
    order = {k: i for i, k in enumerate(meta["tracks"])}
    speeds = {v: i for i, v in enumerate(meta["speeds_kph"])}
    ctrls = {c: i for i, c in enumerate(meta["controllers"])}
    rows.sort(key=lambda r: (order.get(r["track"], 0), speeds.get(r["speed_kph"], 0), ctrls.get(r["controller"], 0),
                             -1 if r.get("model_seed") is None else r["model_seed"], r["seed"]))
    fields = [f for f in row_fields() if any(f in r for r in rows)]
    with outputs.OutputFolder(out) as folder:
        outputs.write_results(folder, rows, meta, fields, list(meta.get("overrides") or {}),
                              format_table(rows, meta.get("overrides")))
        folder.commit()
    return rows


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = __doc__.split("\n\n")[0]
    parser.add_argument("folders", nargs="+", metavar="DIR", help="comparison output folders")
    parser.add_argument("--out", required=True, metavar="DIR", help="the merged comparison's folder")
    parser.set_defaults(func=main, parser=parser)


def main(args: argparse.Namespace) -> int:
    try:
        rows = merge(args.folders, args.out)
    except ValueError as exc:
        args.parser.error(str(exc))
    print((Path(args.out) / "table.md").read_text())
    print(f"merged {len(rows)} runs from {len(args.folders)} comparisons into {args.out}")
    return 0
