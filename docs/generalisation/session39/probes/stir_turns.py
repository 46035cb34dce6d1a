"""Session 39: how the stir's revolution is counted, step by step, for a policy or the demonstrator.

``StirSpoon.track`` sums the bowl's angle about the cup's axis while the bowl is inside and at least 5 mm off the
axis, each step's change wrapped to [-pi, pi]; a revolution is 2 pi summed. This probe records, for every step of
every episode, the bowl's offset from the axis while inside, and reports what the count was made of: the steps
inside, the median radius, the largest step's angle, and how much of the sum came from steps that turned more
than 0.6 rad in one 0.1 s step (the demonstrator turns 0.13-0.20 rad a step) or against the episode's final sense.

Usage: python docs/generalisation/session39/probes/stir_turns.py CKPT SPLIT EPISODES [SEED] > out.jsonl
       python docs/generalisation/session39/probes/stir_turns.py --demos STORE > out.jsonl
"""

from __future__ import annotations

import json
import sys

import numpy as np

from acpl.sim.tasks import StirSpoon, wrap

#: a step's angle beyond this (rad) is not a stir's motion: the demonstrator turns 0.13-0.20 rad a step
FAST = 0.6
#: the stricter count measured beside the old one, with StirSpoon's own margins (since session 40 the library's
#: count): a step turning more than MAX_STEP (rad), or the sum falling back more than BACK (rad) from its furthest
#: in its sense, starts the count again (steps out of the cup or within 5 mm of its axis are left out)
MAX_STEP, BACK = StirSpoon.MAX_STEP, StirSpoon.MAX_BACK


def strict(offsets: list) -> tuple[bool, float]:
    """Whether ``offsets`` make a revolution under the stricter count, and its furthest sum (rad)."""
    last, turned, best = None, 0.0, 0.0
    for d in offsets:
        if d is None or np.hypot(*d) < 0.005:
            last = None  # out of the cup or on its axis: not counted, as today
            continue
        a = float(np.arctan2(d[1], d[0]))
        if last is not None:
            step = wrap(a - last)
            turned += step
            if abs(step) > MAX_STEP or abs(best) - abs(turned) > BACK or (best and np.sign(turned) != np.sign(best)):
                turned, best = 0.0, 0.0
            elif abs(turned) > abs(best):
                best = turned
            if abs(best) >= 2 * np.pi:
                return True, float(best)
        last = a
    return False, float(best)


def summarise(offsets: list, success: bool | None = None, **extra) -> dict:
    """What the summed angle of ``offsets`` (each the bowl's (x, y) offset from the axis, m, or None outside) was
    made of, by StirSpoon.track's rule."""
    last, turned, steps = None, 0.0, []
    radii = []
    for d in offsets:
        if d is None or np.hypot(*d) < 0.005:
            last = None
            continue
        radii.append(float(np.hypot(*d)))
        a = float(np.arctan2(d[1], d[0]))
        if last is not None:
            steps.append(wrap(a - last))
            turned += steps[-1]
        last = a
        if abs(turned) >= 2 * np.pi:
            break
    s = np.asarray(steps)
    strict_ok, strict_best = strict(offsets)
    sense = np.sign(s.sum()) if len(s) else 0.0
    return {**extra, "success": success, "counted": bool(abs(turned) >= 2 * np.pi), "turned": round(float(turned), 2),
            "strict_counted": strict_ok, "strict_best": round(strict_best, 2),
            "inside_steps": len(radii), "median_radius_mm": round(1000 * float(np.median(radii)), 1) if radii else None,
            "largest_step_rad": round(float(np.abs(s).max()), 2) if len(s) else None,
            "from_fast_steps_rad": round(float(s[np.abs(s) > FAST].sum()), 2) if len(s) else 0.0,
            "against_sense_rad": round(float(s[np.sign(s) == -sense].sum()), 2) if len(s) else 0.0}


def from_demos(store: str) -> None:
    from acpl.data import load_store

    for ep in load_store(store):
        bowl, rim = ep.extras["afford/spoon/bowl"][:, :3, 3], ep.extras["afford/cup/rim"][:, :3, 3]
        offsets = [(b[:2] - r[:2]) if (np.hypot(*(b[:2] - r[:2])) < 0.035 and b[2] < r[2]) else None
                   for b, r in zip(bowl, rim)]  # the nominal cup: inner radius 35 mm (38 less a 3 mm wall)
        print(json.dumps(summarise(offsets, bool(ep.attrs["success"]), seed=int(ep.attrs["seed"]))), flush=True)


def from_policy(ck: str, split: str, episodes: int, seed: int) -> None:
    from acpl.compute import use_threads
    from acpl.perception.sources import make_env
    from acpl.policy import load
    from acpl.runtime import run_policy

    use_threads(1)
    policy = load(ck)
    env = make_env("stir-spoon", split, start=policy.start_mode, arm=policy.arm)
    for s in range(seed, seed + episodes):
        offsets: list = []
        r = run_policy(env, policy, s, on_step=lambda e: offsets.append(e.task.bowl_in_cup(e.world)))
        print(json.dumps(summarise(offsets, bool(r.outcome.success), seed=s, reason=str(r.outcome.reason),
                                   steps=int(r.outcome.steps))), flush=True)


if __name__ == "__main__":
    if sys.argv[1] == "--demos":
        from_demos(sys.argv[2])
    else:
        from_policy(sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]) if len(sys.argv) > 4 else 1000)
