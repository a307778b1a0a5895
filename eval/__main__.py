"""Command line: ``python -m eval compare ...``, ``python -m eval merge ...``, ``python -m eval sweep ...``,
``python -m eval bound ...`` and ``python -m eval bench [clothoid|controllers|env|tracks|sweep|all]``."""
from __future__ import annotations

import argparse
import importlib
import sys

from envs import headless

#: bench target -> its module (each has ``run(quick)`` and ``format_table(result)``).
BENCH_TARGETS = {"clothoid": "eval.bench_clothoid", "controllers": "eval.bench_controllers", "env": "eval.bench_env",
                 "tracks": "eval.bench_tracks", "sweep": "eval.bench_sweep"}


def _bench(args: argparse.Namespace) -> int:
    from eval.io import write_json

    targets = list(BENCH_TARGETS) if args.target == "all" else [args.target]
    report = {}
    for target in targets:
        mod = importlib.import_module(BENCH_TARGETS[target])
        result = mod.run(quick=args.quick)
        print(mod.format_table(result))
        print()
        report[target] = result
    if args.json:
        write_json(args.json, report)
    return 0


def main(argv: list[str] | None = None) -> int:
    headless()
    from eval import compare

    parser = argparse.ArgumentParser(prog="python -m eval", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="benchmarks, each beside its anchor")
    bench.add_argument("target", nargs="?", default="all", choices=[*BENCH_TARGETS, "all"])
    bench.add_argument("--quick", action="store_true", help="tiny sizes (a smoke run, not a measurement)")
    bench.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    bench.set_defaults(func=_bench)

    compare.add_arguments(sub.add_parser("compare", help="compare controllers (the paper's Table 1)"))
    from eval import merge
    merge.add_arguments(sub.add_parser("merge", help="merge comparisons of the same env config into one"))

    from eval import sweep
    sweep.add_arguments(sub.add_parser("sweep", help="robustness sweeps over config keys and controller parameters"))

    from eval import bound as bound_mod  # casadi is imported only when a bound is solved
    bound_mod.add_arguments(sub.add_parser("bound", help="the physical limit: an offline optimal-control bound"))

    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
