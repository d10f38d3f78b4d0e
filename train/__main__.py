"""``python -m train evaluate ...``: the project's experiment commands."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .scenarios import SUITES


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m train")
    sub = parser.add_subparsers(dest="command", required=True)
    ev = sub.add_parser("evaluate", help="evaluate policies on a scenario suite")
    ev.add_argument("--policy", nargs="+", required=True,
                    help="controller names or paths of saved SB3 models")
    ev.add_argument("--suite", default="standard", choices=sorted(SUITES))
    ev.add_argument("--out", type=Path, required=True, help="output folder")
    ev.add_argument("--seed", type=int, default=0)
    ev.add_argument("--no-plots", action="store_true")
    args = parser.parse_args(argv)
    from .evaluate import evaluate

    try:
        evaluate(args.policy, args.suite, args.out, seed=args.seed, plots=not args.no_plots)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
