"""Session 38: how close each arm joint comes to its limit on one start, for the scripted demonstrator and for a
policy, with the tool's position when the closest joint is closest (the joint-limit failures' explanation).

Usage: python docs/generalisation/session38/probes/joint_margins.py TASK SPLIT CHECKPOINT SEED [SEED ...]
Prints one line a (seed, who): the outcome, each joint's smallest margin to its limit (deg), and the tool there.
"""

from __future__ import annotations

import sys

import numpy as np

import acpl.sim.robot as robot
from acpl.perception.sources import make_env
from acpl.policy import load
from acpl.runtime import ScriptedPolicy, run_policy

_ticks: list[tuple[np.ndarray, np.ndarray]] = []
_monitor = robot.Panda._monitor


def _logged(self, T_world_target):
    _ticks.append((np.minimum(self.q - self.jnt_range[:, 0], self.jnt_range[:, 1] - self.q), self.tool_pose()[:3, 3]))
    return _monitor(self, T_world_target)


def main() -> None:
    task, split, ck, *seeds = sys.argv[1:]
    robot.Panda._monitor = _logged
    policy = load(ck)
    env = make_env(task, split, start=policy.start_mode, arm=policy.arm)
    for s in map(int, seeds):
        for who in ("demonstrator", "policy"):
            _ticks.clear()
            r = run_policy(env, ScriptedPolicy(env, task, s) if who == "demonstrator" else policy, s)
            margins = np.array([m for m, _ in _ticks])
            j = int(np.argmin(margins.min(0)))
            k = int(np.argmin(margins[:, j]))
            print(f"{s} {who:12s} {'success' if r.outcome.success else r.outcome.failure.value:12s} "
                  f"margins (deg) {np.round(np.rad2deg(margins.min(0)), 1).tolist()}  closest joint {j + 1} "
                  f"at tool {np.round(_ticks[k][1], 3).tolist()}")


if __name__ == "__main__":
    main()
