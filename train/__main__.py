"""Command line of the trainers (each agent trained by one command; ``make train`` runs them all)::

    python -m train demos          # the clothoid expert's demonstrations, a Minari dataset
    python -m train bc             # behaviour cloning of the expert
    python -m train ppo            # PPO from scratch
    python -m train bc-ppo         # cloning, then PPO fine-tuning
    python -m train residual-ppo   # PPO correction on top of the expert
    python -m train curves         # learning curves (PNG) and the return-vs-error rank check
    python -m train export-sb3     # a shipped model as an SB3 .zip (PPO.load, rl_zoo3.enjoy)
"""
from __future__ import annotations

import argparse
import sys

from envs import headless


def main(argv: list[str] | None = None) -> int:
    headless()
    from train import bc, curves, demos, ppo

    parser = argparse.ArgumentParser(prog="python -m train", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    commands = [("demos", demos, "roll out the clothoid expert into a Minari dataset"),
                ("bc", bc, "behaviour cloning of the clothoid expert"),
                ("ppo", ppo, "PPO from scratch"),
                ("bc-ppo", ppo, "behaviour cloning, then PPO fine-tuning"),
                ("residual-ppo", ppo, "PPO learns a bounded correction to the clothoid expert"),
                ("curves", curves, "learning curves of the shipped models (PNG) and the rank check"),
                ("export-sb3", curves, "write a shipped model as an SB3 .zip")]
    for name, mod, text in commands:
        p = sub.add_parser(name, help=text, description=text)
        (curves.add_export_arguments if name == "export-sb3" else mod.add_arguments)(p)
        p.set_defaults(parser=p)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
