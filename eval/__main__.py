"""Command line: ``python -m eval compare ...``, ``python -m eval bound ...`` and
``python -m eval bench [clothoid|controllers|env|all]``."""
from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "offscreen")
os.environ.setdefault("MPLBACKEND", "Agg")

BENCH_TARGETS = ("clothoid", "controllers", "env")


def _bench(args: argparse.Namespace) -> int:
    targets = BENCH_TARGETS if args.target == "all" else (args.target,)
    report = {}
    for target in targets:
        if target == "clothoid":
            from eval import bench_clothoid as mod
        elif target == "controllers":
            from eval import bench_controllers as mod
        else:
            from eval import bench_env as mod
        result = mod.run(quick=args.quick)
        print(mod.format_table(result))
        print()
        report[target] = result
    if args.json:
        tmp = args.json + ".tmp"
        with open(tmp, "w") as fh:
            json.dump(report, fh, indent=2)
        os.replace(tmp, args.json)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m eval", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    bench = sub.add_parser("bench", help="benchmarks, each beside its anchor")
    bench.add_argument("target", nargs="?", default="all", choices=BENCH_TARGETS + ("all",))
    bench.add_argument("--quick", action="store_true", help="tiny sizes (a smoke run, not a measurement)")
    bench.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    bench.set_defaults(func=_bench)

    try:
        from eval import compare as compare_mod
    except ImportError:  # pragma: no cover - while the comparison is being built
        compare_mod = None
    if compare_mod is not None:
        compare_mod.add_arguments(sub.add_parser("compare", help="compare controllers (the paper's Table 1)"))

    from eval import bound as bound_mod  # casadi is imported only when a bound is solved
    bound_mod.add_arguments(sub.add_parser("bound", help="the physical limit: an offline optimal-control bound"))

    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
