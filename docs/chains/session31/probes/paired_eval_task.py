"""Pair two `acpl eval-task` results (results.json of the same composition, split and chain seeds) chain by chain:
both / only A / only B / neither, the two-sided sign test's p and each one's failure reasons.
Usage: paired_eval_task.py A/results.json B/results.json"""
import json
import sys
from collections import Counter
from math import comb


def sign_p(a: int, b: int) -> float:
    n, k = a + b, min(a, b)
    return 1.0 if n == 0 else min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2 ** n)


def pair(a: dict, b: dict) -> str:
    """The table columns A | B | both / only A / only B / neither | sign p | A's failures | B's failures
    of two chain results (``per_episode`` rows with seed, success and reason)."""
    ea = {e["seed"]: e for e in a["per_episode"]}
    eb = {e["seed"]: e for e in b["per_episode"]}
    seeds = sorted(set(ea) & set(eb))
    both = sum(ea[s]["success"] and eb[s]["success"] for s in seeds)
    oa = sum(ea[s]["success"] and not eb[s]["success"] for s in seeds)
    ob = sum(eb[s]["success"] and not ea[s]["success"] for s in seeds)
    fa = Counter(ea[s]["reason"] for s in seeds if not ea[s]["success"])
    fb = Counter(eb[s]["reason"] for s in seeds if not eb[s]["success"])
    fmt = lambda c: ", ".join(f"{k} {v}" for k, v in c.most_common()) or "-"  # noqa: E731
    return (f"{both + oa}/{len(seeds)} | {both + ob}/{len(seeds)} | {both} / {oa} / {ob} / "
            f"{len(seeds) - both - oa - ob} | {sign_p(oa, ob):.2f} | {fmt(fa)} | {fmt(fb)} |")


if __name__ == "__main__":
    a, b = (json.load(open(p)) for p in sys.argv[1:3])
    print(f"| {a['composition']} | {a['split'].upper()} | {pair(a, b)}")
