"""Closed-loop evaluation: success rates with Wilson intervals and failure classes."""

from __future__ import annotations

import math
import os
from collections import Counter

import numpy as np

from acpl.errors import InputError
from acpl.jsonio import write_json
from acpl.outcome import FAILURE_CLASSES, REASONS
from acpl.progress import progress_bar
from acpl.runtime import run_policy
from acpl.perception.sources import make_env
from acpl.sim.env import TeaEnv
from acpl.sim.instances import check_instance_count, describe, instance



def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval for a binomial proportion."""
    if n <= 0:
        raise InputError("wilson_interval needs n >= 1")
    if not 0 <= successes <= n:
        raise InputError(f"successes must be in [0, {n}], got {successes}")
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # never past the rate itself (rounding left 10/10's upper end at 0.9999999999999999, which a
    # plot's error bar refuses): at 0 or n successes one end is then exactly 0 or 1
    return float(max(0.0, min(centre - half, p))), float(min(1.0, max(centre + half, p)))


def sign_test(only_a: int, only_b: int) -> float:
    """Two-sided exact sign test (McNemar's exact test) for paired episodes: the chance, if
    either variant were as likely as the other to be the one that succeeds on a discordant
    pair, of a split at least as uneven as ``only_a`` against ``only_b``. 1.0 with no
    discordant pair."""
    if only_a < 0 or only_b < 0:
        raise InputError(f"discordant pair counts must be >= 0, got {only_a} and {only_b}")
    n = only_a + only_b
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(only_a, only_b) + 1)) / 2 ** n
    return float(min(1.0, 2 * tail))


def summarise(episodes: list[dict]) -> dict:
    n = len(episodes)
    k = sum(e["success"] for e in episodes)
    lo, hi = wilson_interval(k, n)
    counts = Counter(e["failure"] for e in episodes if not e["success"])
    reasons = Counter(e.get("reason") for e in episodes if not e["success"] and e.get("reason"))
    return {
        "episodes": n,
        "success_rate": k / n,
        "ci_low": lo,
        "ci_high": hi,
        "failures": {c: counts.get(c, 0) for c in FAILURE_CLASSES},
        "reasons": {r: reasons.get(r, 0) for r in REASONS if reasons.get(r, 0)},
        "per_episode": episodes,
    }


def instance_of_episode(j: int, instances: int) -> int:
    """The object instance episode ``j`` (0-based) runs on: 0 (the nominal tea set) when
    ``instances`` is 0, else held-out instance ``1 + j % instances`` (``acpl.sim.instances``)."""
    return 0 if instances == 0 else 1 + j % instances


def summarise_instances(rows: list[dict], objects) -> dict:
    """Per instance: episodes, successes and the varied sizes of each of ``objects`` (body
    names; rows carry ``instance``)."""
    out = {}
    for k in sorted({r["instance"] for r in rows}):
        mine = [r for r in rows if r["instance"] == k]
        out[str(k)] = {"episodes": len(mine), "successes": sum(r["success"] for r in mine),
                       "objects": {name: describe(instance(name, k)) for name in objects}}
    return out


def evaluate(policy, task: str, split: str, episodes: int, seed: int, progress: bool = True,
             env: TeaEnv | None = None, perception: str = "truth", instances: int = 0,
             base_speed: float = 0.0, base_compensation: bool = True) -> dict:
    """Roll ``policy`` out on ``episodes`` seeds ``seed, seed+1, ...``; the affordance
    frame comes from ``perception`` (truth, aruco, vision, vision-oracle; see TeaEnv).
    Episodes start as the policy's demonstrations did (``policy.start_mode``), on the arm
    they were recorded with (``policy.arm``). ``instances`` > 0 runs episode ``j`` with the
    task's objects at held-out instance ``1 + j % instances`` (:func:`instance_of_episode`;
    the starts are the nominal evaluation's, so the two pair up) and adds per-instance
    counts (``instances`` in the result). ``base_speed`` > 0 (m/s) sways the robot's base
    during every episode (:class:`acpl.sim.base.BaseSway`; truth perception only); with
    ``base_compensation`` the arm's controller holds each step's target in the room and the
    loop carries a chunk's queued actions along with the base's motion (``TeaEnv``,
    :func:`acpl.runtime.drive`), without, targets ride along with the base."""
    check_instance_count(instances)
    if env is not None and (instances or base_speed):
        raise InputError("give an env, or instances and a base speed, not both (an env holds its own world)")
    envs: dict[int, TeaEnv] = {} if env is None else {0: env}

    def env_for(k: int) -> TeaEnv:
        if k not in envs:
            envs[k] = make_env(task, split, perception=perception, start=getattr(policy, "start_mode", "home"),
                               arm=getattr(policy, "arm", None), instance=k, base_speed=base_speed,
                               base_compensation=base_compensation)
        return envs[k]

    env_for(instance_of_episode(0, instances))  # bad settings fail here, before the progress bar
    rows = []
    bar = progress_bar(range(seed, seed + episodes), desc=f"eval {task}/{policy.cfg.frame}/{split}", enabled=progress)
    for j, s in enumerate(bar):
        k = instance_of_episode(j, instances)
        env = env_for(k)
        r = run_policy(env, policy, s, base_compensation=base_compensation)
        row = {"seed": s, "success": bool(r.outcome.success), "failure": r.outcome.failure,
               "reason": r.outcome.reason, "steps": r.outcome.steps, "approach_steps": env.approach_steps}
        if instances:
            row["instance"] = k
        rows.append(row)
        bar.set_postfix(success=f"{np.mean([x['success'] for x in rows]):.0%}")
    out = summarise(rows)
    if instances:
        out["instances"] = summarise_instances(rows, env.world.bodies)
    out.update({"task": task, "frame": policy.cfg.frame, "split": split, "seed": seed, "start_mode": env.start_mode,
                "perception": "truth" if env.tracker is None else env.tracker.name, "instance_count": instances,
                "base_speed": base_speed, "base_compensation": base_compensation,
                "backend": policy.network_backend(1) if hasattr(policy, "network_backend") else None})
    return out


def evaluate_checkpoint(checkpoint: str, split: str, episodes: int, seed: int, out: str,
                        task: str | None = None, perception: str = "truth", sampler: str | None = None,
                        inference_steps: int | None = None, other_task: bool = False, instances: int = 0,
                        base_speed: float = 0.0, base_compensation: bool = True,
                        temporal_ensemble: float | None = None) -> dict:
    """Evaluate a checkpoint folder and write ``out/results.json``; ``sampler`` and
    ``inference_steps`` override the checkpoint's; ``temporal_ensemble`` (ACT's m) predicts a
    chunk every step and executes the ensemble (``PolicyConfig.temporal_ensemble``); ``instances``, ``base_speed`` and
    ``base_compensation`` as in :func:`evaluate`. ``task`` defaults to the checkpoint's
    own sub-task; another one is refused unless ``other_task`` (a transfer test)."""
    from acpl.policy import load

    policy = load(checkpoint)
    if sampler is not None:
        policy.cfg.sampler = policy.check_sampler(sampler)
    if inference_steps is not None:
        policy.cfg.inference_steps = inference_steps
    if temporal_ensemble is not None:
        policy.cfg.temporal_ensemble, policy.cfg.n_action_steps = temporal_ensemble, 1
    policy.cfg.validate()
    if task is None and policy.task is None:
        raise InputError(f"{checkpoint} does not record its task; pass --task")
    if task is not None and policy.task is not None and task != policy.task and not other_task:
        raise InputError(f"{checkpoint} was trained on {policy.task!r}, not {task!r}; "
                         f"leave out --task, or pass --other-task to run it on {task!r} anyway")
    task = task or policy.task
    res = evaluate(policy, task, split, episodes, seed, perception=perception, instances=instances,
                   base_speed=base_speed, base_compensation=base_compensation)
    res.update({"checkpoint": checkpoint, "sampler": policy.cfg.sampler, "inference_steps": policy.cfg.inference_steps,
                "n_action_steps": policy.cfg.n_action_steps, "temporal_ensemble": policy.cfg.temporal_ensemble})
    write_json(os.path.join(out, "results.json"), res)
    return res


def start_state_coverage(policy, task: str, split: str, seeds: list[int], train_episodes=None) -> dict:
    """How far the policy's start states lie outside its training range.

    Each start state is normalised with the policy's min-max normaliser, which
    maps the training data to [-1, 1]; a value beyond that is extrapolation.
    Returns the median over seeds of the largest |value| and the fraction of
    seeds with any value beyond 1.1, with the dimensions most often beyond.
    With ``train_episodes``, also each start's tool rotation in the frame against
    the nearest training start (degrees): a shift the demonstrations never showed.
    """
    from acpl import frames as F
    from acpl.data import clocked
    from acpl.geometry import rotation_angle

    env = TeaEnv(task, split, start=getattr(policy, "start_mode", "home"), arm=getattr(policy, "arm", None))
    cfg = policy.cfg

    def R_frame_tool(T_tool, T_aff, anchor):
        T_frame = F.frame_pose(cfg.frame, T_tool[None], T_aff[None], anchor)
        return T_frame[:3, :3].T @ T_tool[:3, :3]

    train_R = [R_frame_tool(ep.T_world_tool[0], ep.T_world_afford[0], ep.anchor(cfg.frame))
               for ep in (train_episodes or [])]
    worst, dims, shifts = [], Counter(), []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        anchor = F.frame_anchor(cfg.frame, env.p_world_tool_start, env.p_world_reference)
        T_tool = np.repeat(obs["T_world_tool"][None], cfg.n_obs, 0)
        T_aff = np.repeat(obs["T_world_afford"][None], cfg.n_obs, 0)
        T_frame = F.frame_pose(cfg.frame, T_tool, T_aff, anchor)
        site = getattr(cfg, "tool_site", None)  # the state shows the held object's site as the tool
        T_shown = T_tool if site is None else np.repeat(env.site_pose(site)[None], cfg.n_obs, 0)
        held = getattr(cfg, "held_site", None)
        T_held = None if held is None else np.repeat(env.site_pose(held)[None], cfg.n_obs, 0)
        states = F.encode_state(cfg.frame, T_frame, T_shown, T_aff, np.full(cfg.n_obs, obs["gripper"]),
                                 round_afford=bool(cfg.round_afford), T_world_held=T_held)
        x = policy.state_norm.normalise(clocked(states, 0.0) if cfg.clock else states)
        worst.append(float(np.abs(x).max()))
        if train_R:
            R = R_frame_tool(obs["T_world_tool"], obs["T_world_afford"], anchor)
            shifts.append(float(np.rad2deg(min(rotation_angle(Rt.T @ R) for Rt in train_R))))
        dims.update(int(d) for d in np.flatnonzero(np.abs(x[-1]) > 1.1))
    names = ["tool x", "tool y", "tool z"] + [f"tool r{i}" for i in range(6)] + [f"afford r{i}" for i in range(6)] + ["gripper"]
    names += [] if cfg.frame in F.AFFORDANCE_FRAMES else ["afford x", "afford y", "afford z"]
    if getattr(cfg, "held_site", None) is not None:
        names += ["held x", "held y", "held z"] + [f"held r{i}" for i in range(6)]
    names += ["clock"] if cfg.clock else []
    return {
        "median_max_abs": float(np.median(worst)),
        "fraction_beyond": float(np.mean(np.array(worst) > 1.1)),
        "dims_beyond": {names[d]: c for d, c in dims.most_common(4)},
        "rot_shift_deg": shifts,
    }
