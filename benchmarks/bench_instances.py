"""Are the held-out object instances (``acpl.sim.instances``) feasible? The demonstrator on each.

Usage: python benchmarks/bench_instances.py [--tasks ...] [--instances 10] [--split ood]
                                            [--first-seed 1000] [--jobs 2] [--out FILE]

For every sub-task, episode ``j`` (``j = 0 .. instances-1``) starts from seed
``first-seed + j`` of ``--split`` with the task's objects at instance ``j + 1``, as
``acpl eval --instances`` does; the scripted demonstrator runs it, and the same start
with the nominal tea set beside it. A policy's failure on an instance the demonstrator
also fails says nothing about generalisation: the report's instance tables should be
read against this one. Per cell: successes on instances and nominal, the instances the
demonstrator failed, and each failure's reason.
"""

from __future__ import annotations

import argparse
import os
import sys
from multiprocessing import Pool

os.environ.setdefault("MUJOCO_GL", "egl")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from _results import write_results  # noqa: E402
from acpl.collect import record_episode  # noqa: E402
from acpl.perception.sources import make_env  # noqa: E402
from acpl.sim.tasks import SPLITS, TASKS  # noqa: E402


def demonstrate(task: str, split: str, seed: int, instance: int) -> dict:
    """The demonstrator from ``seed``'s start with the objects at ``instance``: success and reason."""
    attrs = record_episode(make_env(task, split, instance=instance), seed)["attrs"]
    return {"seed": seed, "instance": instance, "success": attrs["success"],
            "reason": None if attrs["success"] else (attrs["reason"] or "unfinished")}


def run_cell(cell: tuple[str, str, int, int]) -> dict:
    task, split, first, n = cell
    pairs = [(demonstrate(task, split, first + j, j + 1), demonstrate(task, split, first + j, 0)) for j in range(n)]
    return {"task": task, "split": split, "instances": n,
            "instance_successes": sum(a["success"] for a, _ in pairs),
            "nominal_successes": sum(b["success"] for _, b in pairs),
            "failed": [{"instance": a["instance"], "seed": a["seed"], "reason": a["reason"]} for a, _ in pairs
                       if not a["success"]],
            "episodes": [a for a, _ in pairs], "nominal": [b for _, b in pairs]}


def markdown(rows: list[dict]) -> str:
    lines = ["| sub-task | split | demonstrator on instances | on the nominal set, same starts | failed instances |",
             "|---|---|---|---|---|"]
    for r in rows:
        failed = ", ".join(f"{f['instance']} ({f['reason']})" for f in r["failed"]) or "none"
        lines.append(f"| {r['task']} | {r['split']} | {r['instance_successes']}/{r['instances']} | "
                     f"{r['nominal_successes']}/{r['instances']} | {failed} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    p.add_argument("--instances", type=int, default=10, help="held-out instances 1..N, one episode each")
    p.add_argument("--split", default="ood", choices=SPLITS)
    p.add_argument("--first-seed", type=int, default=1000)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "results", "instances.json"))
    args = p.parse_args(argv)
    if args.instances < 1:
        p.error(f"--instances must be >= 1, got {args.instances}")
    cells = [(t, args.split, args.first_seed, args.instances) for t in args.tasks]
    with Pool(min(args.jobs, len(cells))) as pool:
        rows = pool.map(run_cell, cells)
    write_results(args.out, {"split": args.split, "first_seed": args.first_seed, "rows": rows}, markdown(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
