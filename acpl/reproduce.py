"""``acpl reproduce``: rerun the paper's experiments and write a report."""

from __future__ import annotations

import argparse


def run(args: argparse.Namespace) -> int:
    print("acpl reproduce: the simulation, policy and evaluation stages are not built yet.")
    return 1
