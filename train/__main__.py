"""Command line: ``python -m train demos ...`` (expert demonstrations) and ``python -m train ppo ...`` (BC + PPO)."""
from __future__ import annotations

import argparse
import sys

from envs import headless


def main(argv: list[str] | None = None) -> int:
    headless()
    from train import demos, ppo

    parser = argparse.ArgumentParser(prog="python -m train", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, mod, text in (("demos", demos, "roll out the clothoid expert and save its demonstrations (.npz)"),
                            ("ppo", ppo, "behaviour cloning from the expert, then PPO fine-tuning; saves an SB3 model")):
        p = sub.add_parser(name, help=text, description=(mod.__doc__ or "").split("\n\n")[0])
        mod.add_arguments(p)
        p.set_defaults(parser=p)
    args = parser.parse_args(argv)
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
