"""Pool session 41's moving-base cells: for each sub-task (cell tag), each condition's successes over training seeds
0-2 (n = 60, Wilson 95%), per seed, failure reasons, and the conditions paired episode by episode.

Cells are `acpl eval` folders named TAG-sSEED-COND (COND: fh5 = base at 5 cm/s, the lead and the history kept in the
room, the code after both changes; ff5 = the lead alone, ebe2b84; none5 = neither, e2830f1; fh2 and fh10 = both
changes at 2 and 10 cm/s; fixed = a fixed base).
Usage: python pool.py CELLS_DIR [FIGURE.png] > table.md
"""
import json
import os
import sys
from collections import Counter, defaultdict
from math import comb

from acpl.evaluate import wilson_interval

CONDS = ("fixed", "fh2", "fh5", "fh10", "ff5", "none5")


def sign_p(a: int, b: int) -> float:
    n, k = a + b, min(a, b)
    return 1.0 if n == 0 else min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2 ** n)


LABELS = {"fixed": "fixed base", "fh5": "5 cm/s, lead + room-kept history", "ff5": "5 cm/s, lead only",
          "none5": "5 cm/s, neither (session 40)", "fh10": "10 cm/s, lead + room-kept history",
          "fh2": "2 cm/s, lead + room-kept history"}


def plot(rates: dict, path: str) -> None:
    """Grouped bars: each sub-task's success under each condition, with Wilson 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tags = list(rates)
    fig, ax = plt.subplots(figsize=(1.6 * len(tags) + 4, 3.6))
    width = 0.8 / len(CONDS)
    for i, cond in enumerate(CONDS):
        xs, ys, lo, hi = [], [], [], []
        for j, tag in enumerate(tags):
            if cond in rates[tag]:
                k, n = rates[tag][cond]
                a, b = wilson_interval(k, n)
                xs.append(j + (i - (len(CONDS) - 1) / 2) * width)
                ys.append(100 * k / n)
                lo.append(100 * (k / n - a))
                hi.append(100 * (b - k / n))
        ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, label=LABELS[cond])
    ax.set_xticks(range(len(tags)), tags, fontsize=8)
    ax.set_ylabel("OOD success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title("A moving base (Fig. 10): the library's policies, OOD, 3 training seeds", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


SPEEDS = {"fixed": 0, "fh2": 2, "fh5": 5, "fh10": 10}  # cm/s, the loop with both changes (a fixed base has no loop change)


def plot_speeds(rates: dict, path: str) -> None:
    """Fig. 10's curve: success against the base's peak speed, per sub-task measured at more than two speeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for tag, by_cond in rates.items():
        pts = sorted((SPEEDS[c], k, n) for c, (k, n) in by_cond.items() if c in SPEEDS)
        if len(pts) < 3:
            continue
        xs = [v for v, _, _ in pts]
        ys = [100 * k / n for _, k, n in pts]
        ci = [wilson_interval(k, n) for _, k, n in pts]
        line = ax.plot(xs, ys, marker="o", label=tag)[0]
        ax.fill_between(xs, [100 * a for a, _ in ci], [100 * b for _, b in ci], color=line.get_color(), alpha=0.12)
    ax.set_xlabel("base's peak speed (cm/s)")
    ax.set_ylabel("OOD success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize=7, loc="lower left")
    ax.set_title("Success against the base's speed (session 41's loop; n = 60 a point)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main(root: str, figure: str | None = None) -> None:
    cells = defaultdict(dict)  # tag -> cond -> seed -> results
    for name in sorted(os.listdir(root)):
        path = os.path.join(root, name, "results.json")
        if not os.path.isfile(path):
            continue
        tag, seed, cond = name.rsplit("-", 2)
        cells[tag].setdefault(cond, {})[int(seed[1:])] = json.load(open(path))
    print("| sub-task (cells) | " + " | ".join(CONDS) + " | paired ff5 vs none5 (only ff5 / only none5, p) | "
          "paired fh5 vs ff5 | paired fh5 vs fixed | failures fh5 | failures ff5 | failures none5 |")
    print("|---|" + "---|" * (len(CONDS) + 6))
    rates = {}
    for tag, by_cond in cells.items():
        row, eps = [tag], {}
        for cond in CONDS:
            seeds = by_cond.get(cond, {})
            if not seeds:
                row.append("-")
                continue
            eps[cond] = {(s, e["seed"]): e for s, r in seeds.items() for e in r["per_episode"]}
            k, n = sum(e["success"] for e in eps[cond].values()), len(eps[cond])
            rates.setdefault(tag, {})[cond] = (k, n)
            lo, hi = wilson_interval(k, n)
            per = " / ".join(f"{100 * seeds[s]['success_rate']:.0f}" for s in sorted(seeds))
            row.append(f"{k}/{n} ({100 * k / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}]; {per})")
        for a, b in (("ff5", "none5"), ("fh5", "ff5"), ("fh5", "fixed")):
            if a in eps and b in eps:
                keys = set(eps[a]) & set(eps[b])
                oa = sum(eps[a][x]["success"] and not eps[b][x]["success"] for x in keys)
                ob = sum(eps[b][x]["success"] and not eps[a][x]["success"] for x in keys)
                row.append(f"{oa} / {ob} (p {sign_p(oa, ob):.2f}; n {len(keys)})")
            else:
                row.append("-")
        for cond in ("fh5", "ff5", "none5"):
            c = Counter((e["failure"] or "?") if e["reason"] is None else e["reason"]
                        for e in eps.get(cond, {}).values() if not e["success"])
            row.append(", ".join(f"{k} {v}" for k, v in c.most_common()) or "-")
        print("| " + " | ".join(row) + " |")
    if figure:
        plot(rates, figure)
        plot_speeds(rates, figure.replace(".png", "-speed.png"))


if __name__ == "__main__":
    main(*sys.argv[1:3])
