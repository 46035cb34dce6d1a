"""The ``acpl`` command line."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acpl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="rerun the paper's experiments and write a report")
    mode = rep.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="small run (default)")
    mode.add_argument("--full", action="store_true", help="every cell, >= 50 episodes each")
    rep.add_argument("--out", default="runs/reproduce", help="report folder")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command == "reproduce":
        from acpl.reproduce import run

        return run(args)
    return 2


if __name__ == "__main__":
    sys.exit(main())
