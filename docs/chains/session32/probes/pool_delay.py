"""Pool the hand-over delay's paired cells over training seeds 0-2 (chain seeds 1100-1124 at every seed):
session 31's seed-0 cells and seed-1 utilise-teapot cells, session 32's seed-1 cup and seed-2 cells. Per cell and in
all: chains done under `--hold 8` and under `--hold 8 --delay 16` with 95% Wilson intervals, per seed, the paired
counts (only hold / only delay) and the exact sign test's p.
Run from this folder: python pool_delay.py > pool_delay.txt"""
import json
import os

from acpl.evaluate import sign_test, wilson_interval

HERE = os.path.dirname(os.path.abspath(__file__))
S31, S32 = os.path.join(HERE, "../../session31"), os.path.join(HERE, "..")


def path(seed: int, rule: str, comp: str, split: str) -> str:
    """Where a cell's results.json copy lies: seed 0 in session 31's delay/, the teapot's seed 1 in its delay-s1/,
    the cup's seed 1 and every seed-2 cell in session 32's delay-s1s2/."""
    if seed == 0:
        return os.path.join(S31, "delay", f"{rule}-{comp}-{split}.json")
    if seed == 1 and comp == "utilise-teapot":
        return os.path.join(S31, "delay-s1", f"{rule}-{comp}-{split}.json")
    return os.path.join(S32, "delay-s1s2", f"{rule}-s{seed}-{comp}-{split}.json")


def pct(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / n:.0f}% [{100 * lo:.0f}, {100 * hi:.0f}] ({k}/{n})"


print("| composition | split | `--hold 8` | per seed | `--hold 8 --delay 16` | per seed | only hold / only delay | sign p |")
print("|---|---|---|---|---|---|---|---|")
total = {"hold8": 0, "delay16": 0, "n": 0, "oa": 0, "ob": 0}
for comp in ("cup-rearrangement", "utilise-teapot"):
    for split in ("ind", "ood"):
        k = {"hold8": [], "delay16": []}
        oa = ob = n = 0
        for seed in (0, 1, 2):
            a, b = ({e["seed"]: e["success"] for e in json.load(open(path(seed, r, comp, split)))["per_episode"]}
                    for r in ("hold8", "delay16"))
            assert set(a) == set(b), (seed, comp, split)
            k["hold8"].append(sum(a.values()))
            k["delay16"].append(sum(b.values()))
            oa += sum(a[s] and not b[s] for s in a)
            ob += sum(b[s] and not a[s] for s in a)
            n += len(a)
        ka, kb = sum(k["hold8"]), sum(k["delay16"])
        total.update(hold8=total["hold8"] + ka, delay16=total["delay16"] + kb, n=total["n"] + n, oa=total["oa"] + oa,
                     ob=total["ob"] + ob)
        print(f"| {comp} | {split.upper()} | {pct(ka, n)} | {' / '.join(map(str, k['hold8']))} | {pct(kb, n)} | "
              f"{' / '.join(map(str, k['delay16']))} | {oa} / {ob} | {sign_test(oa, ob):.2g} |")
print(f"| all | | {pct(total['hold8'], total['n'])} | | {pct(total['delay16'], total['n'])} | | "
      f"{total['oa']} / {total['ob']} | {sign_test(total['oa'], total['ob']):.2g} |")
