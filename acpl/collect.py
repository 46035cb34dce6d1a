"""Record scripted demonstrations in the world frame (``acpl collect``)."""

from __future__ import annotations

import json
import os
import shutil

import numpy as np

from acpl.data import DECLARATIONS, DECLARED, write_store
from acpl.errors import InputError
from acpl.jsonio import write_json
from acpl.interface import GRIPPER_CLOSED
from acpl.progress import progress_bar
from acpl.sim.demo import make_demonstrator
from acpl.sim.env import TeaEnv
from acpl.sim.scene import DEFAULT_ARM


#: How the demonstrations' start yaws are chosen: ``random`` draws each (the paper's
#: practice); ``even`` spreads them over the range, episode ``i`` of ``n`` at a random
#: point of the ``i``-th of ``n`` equal parts (jittered stratification), so ten
#: demonstrations leave no part of the range a test can produce without a neighbour;
#: ``ends`` puts episode ``i`` of ``n`` at ``i / (n - 1)`` of the closed range, so the first
#: and last stand at its two ends (on a full turn, where the ends are one yaw, use ``even``).
SPREADS = ("random", "even", "ends")
#: acpl's default since session 14 (docs/generalisation: `even-all`); ``random`` is the paper's practice
DEFAULT_SPREAD = "even"


def spread_quantiles(spread: str, episodes: int, seed: int) -> list[float | None]:
    """Each episode's yaw quantile under ``spread`` (None: drawn by the task)."""
    if spread not in SPREADS:
        raise InputError(f"unknown spread {spread!r}; choose one of {', '.join(SPREADS)}")
    if spread == "random":
        return [None] * episodes
    if spread == "ends":
        return [float(i / (episodes - 1)) if episodes > 1 else 0.5 for i in range(episodes)]
    jitter = np.random.default_rng([seed, 3]).uniform(0.0, 1.0, episodes)
    return [float((i + u) / episodes) for i, u in enumerate(jitter)]


def _spread_over(value_range: tuple[float, float], episodes: int, rng: np.random.Generator) -> list[float]:
    """``episodes`` values spread like the yaws of ``even`` over ``value_range``: one in each
    ``1/episodes`` of it, at a random point of that part, the parts shuffled."""
    low, high = value_range
    parts, jitter = rng.permutation(episodes), rng.uniform(0.0, 1.0, episodes)
    return [float(low + (high - low) * (k + u) / episodes) for k, u in zip(parts, jitter)]


def _check_range(value_range, limit: float, what: str) -> tuple[float, float]:
    low, high = (float(v) for v in value_range)
    if not (np.isfinite(low) and np.isfinite(high)) or not low < high or max(abs(low), abs(high)) > limit:
        raise InputError(f"a held object's {what} range must be two finite numbers low < high within +-{limit:g}, "
                         f"got {list(value_range)}")
    return low, high


def held_turns(turn_range: tuple[float, float] | None, episodes: int, seed: int) -> list[float]:
    """Each episode's grasp turn (rad, ``StartState.held_turn``) for a range ``(low, high)`` in
    degrees, spread over it (one in each ``1/episodes``, in shuffled order, so that the turn
    does not follow the yaw). None: every episode at the canonical grasp (0)."""
    if turn_range is None:
        return [0.0] * episodes
    turns = _spread_over(_check_range(turn_range, 45.0, "turn (degrees)"), episodes, np.random.default_rng([seed, 5]))
    return [float(np.deg2rad(t)) for t in turns]


def held_tilts(tilt_range: tuple[float, float] | None, episodes: int, seed: int) -> list[float]:
    """Each episode's grasp tilt about the tool's x-axis (rad, ``StartState.held_tilt``) for a range
    ``(low, high)`` in degrees, spread as :func:`held_turns` (in an order of its own). None: 0."""
    if tilt_range is None:
        return [0.0] * episodes
    tilts = _spread_over(_check_range(tilt_range, 45.0, "tilt (degrees)"), episodes, np.random.default_rng([seed, 7]))
    return [float(np.deg2rad(t)) for t in tilts]


def held_depths(depth_range: tuple[float, float] | None, episodes: int, seed: int) -> list[float]:
    """Each episode's grasp shift towards the fingertips (m, ``StartState.held_depth``) for a range
    ``(low, high)`` in mm, spread as :func:`held_turns` (in an order of its own). None: 0."""
    if depth_range is None:
        return [0.0] * episodes
    depths = _spread_over(_check_range(depth_range, 30.0, "depth (mm)"), episodes, np.random.default_rng([seed, 6]))
    return [d / 1000.0 for d in depths]


#: The ways a held object's grasp varies over demonstrations: (``StartState`` field and ``collect``
#: argument, the episode and summary attribute, its unit there, the spreading function).
GRASPS = (("held_turn", "held_turn_deg", "deg", held_turns), ("held_tilt", "held_tilt_deg", "deg", held_tilts),
          ("held_depth", "held_depth_mm", "mm", held_depths))
#: ``collect``'s grasp arguments for the one canonical grasp of every held object (the paper's practice)
CANONICAL_GRASP = {key: None for key, *_ in GRASPS}


def grasp_ranges(task: str, **given) -> dict[str, tuple[float, float] | None]:
    """The held grasps' ranges (``held_turn`` and ``held_tilt`` in degrees, ``held_depth`` in mm) a
    collect of ``task`` spreads its demonstrations over: each one given, or for
    :data:`acpl.data.DECLARED` (or not given) the sub-task's own (``SubTask.held_turn``, ``held_tilt``,
    ``held_depth``; None where it declares none: the canonical grasp)."""
    from acpl.sim.tasks import get_task

    spec = get_task(task)
    out = {}
    for key, *_ in GRASPS:
        value = given.get(key, DECLARED)
        out[key] = getattr(spec, key) if value == DECLARED else (None if value is None else tuple(map(float, value)))
    return out


def grasp_values(ranges: dict, episodes: int, seed: int) -> list[dict[str, float]]:
    """Each episode's grasp (``StartState`` units: rad, m) for :func:`grasp_ranges`' ``ranges``."""
    columns = {key: spread(ranges.get(key), episodes, seed) for key, _, _, spread in GRASPS}
    return [{key: column[i] for key, column in columns.items()} for i in range(episodes)]


def record_episode(env: TeaEnv, seed: int, quantile: float | None = None, held_turn: float = 0.0,
                   held_depth: float = 0.0, held_tilt: float = 0.0) -> dict:
    """Run the task's demonstrator from ``reset(seed)`` (its start yaw at ``quantile``
    of the range, if given; a held object's grasp turned by ``held_turn`` rad in the
    fingers, tilted by ``held_tilt`` rad about the tool's x-axis and shifted ``held_depth`` m
    towards the fingertips); return the recording."""
    grasp = {"held_turn": held_turn, "held_tilt": held_tilt, "held_depth": held_depth}
    obs, _ = env.reset(seed=seed, options={"quantile": quantile, **grasp})
    demo = make_demonstrator(env.task, env.world, seed)
    rec: dict[str, list] = {k: [] for k in ("T_world_tool", "T_world_afford", "T_world_cmd", "gripper", "gripper_cmd",
                                            "success")}
    affs: dict[str, list] = {}
    outcome = env.outcome()
    for T_cmd, grip in demo.run():
        rec["T_world_tool"].append(obs["T_world_tool"])
        rec["T_world_afford"].append(obs["T_world_afford"])
        rec["gripper"].append(obs["gripper"])
        rec["T_world_cmd"].append(T_cmd)
        rec["gripper_cmd"].append(float(grip >= GRIPPER_CLOSED))
        for name, T in env.world.affordances().items():
            affs.setdefault(name, []).append(T)
        obs, _, _, _, info = env.step_pose(T_cmd, grip)
        outcome = info["outcome"]
        rec["success"].append(float(env.task.success(env.world, env.memo)))  # after this step's command
        if outcome.failure is not None:
            break
    success = outcome.success or env.task.success(env.world, env.memo)
    n = len(rec["gripper"])
    ep = {k: np.asarray(v) for k, v in rec.items()}
    ep["progress"] = np.linspace(0.0, 1.0, n)
    for name, v in affs.items():
        ep[f"afford/{name}"] = np.asarray(v)
    ep["attrs"] = {
        "task": env.task.name,
        "split": env.split,
        "seed": int(seed),
        "start_mode": env.start_mode,
        "yaw_quantile": quantile,  # None: the start yaw was drawn at random
        **{attr: float(np.rad2deg(grasp[key]) if unit == "deg" else grasp[key] * 1000.0) for key, attr, unit, _ in GRASPS},
        **{k: bool(getattr(env.task, k)) for k in DECLARATIONS},  # the defaults of PolicyConfig.round_afford, hold_frame, mirror
        "held_site": env.task.held_site,  # and of PolicyConfig.held_site
        "tool_site": env.task.tool_site,  # and of PolicyConfig.tool_site
        "arm": env.arm,
        "success": bool(success),
        "failure": outcome.failure,
        "reason": outcome.reason,
        "p_world_tool_start": env.p_world_tool_start.tolist(),
        "p_world_reference": env.p_world_reference.tolist(),
        "start": {k: list(map(float, v)) for k, v in env.start.objects.items()},
    }
    return ep


def collect(task: str, episodes: int, split: str, seed: int, out: str, progress: bool = True,
            start: str = "approach", arm: str = DEFAULT_ARM, spread: str = DEFAULT_SPREAD,
            held_turn: tuple[float, float] | None | str = DECLARED,
            held_depth: tuple[float, float] | None | str = DECLARED,
            held_tilt: tuple[float, float] | None | str = DECLARED) -> dict:
    """Record ``episodes`` demonstrations with seeds ``seed .. seed+episodes-1`` into ``out``;
    ``start`` is the start mode (``acpl.sim.tasks.START_MODES``): with ``approach`` the
    scripted approach to the pre-pose runs before the recording begins. ``arm`` names the
    arm's joint gains (``acpl.sim.scene.ARM_GAINS``); ``spread`` how the start yaws are
    chosen (:data:`SPREADS`); ``held_turn`` ``(low, high)`` degrees: a held object's grasp
    turned in the fingers over that range (:func:`held_turns`), as a policy's own grasp hands
    it on in a chain; ``held_tilt`` ``(low, high)`` degrees: tilted about the tool's x-axis
    (:func:`held_tilts`); ``held_depth`` ``(low, high)`` mm: shifted towards the fingertips
    (:func:`held_depths`); None: the canonical grasp; :data:`acpl.data.DECLARED` (the default):
    the sub-task's own ranges (:func:`grasp_ranges`)."""
    if episodes < 1:
        raise InputError("--episodes must be at least 1")
    ranges = grasp_ranges(task, held_turn=held_turn, held_tilt=held_tilt, held_depth=held_depth)
    quantiles = spread_quantiles(spread, episodes, seed)
    grasps = grasp_values(ranges, episodes, seed)
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)  # an unusable path fails before the work
    env = TeaEnv(task, split, start=start, arm=arm)
    settings = {"task": task, "split": split, "start_mode": start, "arm": arm, "spread": spread,
                "episodes": episodes, "seed": seed}
    settings.update({attr: list(ranges[key]) for key, attr, *_ in GRASPS if ranges[key] is not None})
    cache = _EpisodeCache(out, settings)
    eps = []
    bar = progress_bar(range(seed, seed + episodes), desc=f"collect {task}/{split}", enabled=progress)
    for s, q, grasp in zip(bar, quantiles, grasps):
        ep = cache.get(s)
        if ep is None:
            ep = record_episode(env, s, q, **grasp)
            cache.put(s, ep)
        eps.append(ep)
        bar.set_postfix(success=f"{np.mean([e['attrs']['success'] for e in eps]):.0%}")
    summary = {
        "task": task,
        "split": split,
        "start_mode": start,
        "arm": arm,
        "spread": spread,
        **{attr: settings[attr] for _, attr, *_ in GRASPS if attr in settings},
        "episodes": episodes,
        "seed": seed,
        "success_rate": float(np.mean([e["attrs"]["success"] for e in eps])),
    }
    write_store(out, eps, summary)
    cache.clear()
    return summary


class _EpisodeCache:
    """Episodes of an unfinished ``collect`` kept one file each beside ``out``
    (``OUT.recorded/``), so that an interrupted collect resumes where it stopped and
    records the same episodes; the store itself is only ever written whole. A cache
    made with other settings is discarded."""

    def __init__(self, out: str, settings: dict):
        self.root = out.rstrip("/") + ".recorded"
        path = os.path.join(self.root, "settings.json")
        if os.path.isfile(path):
            with open(path) as f:
                if json.load(f) != settings:
                    self.clear()
        os.makedirs(self.root, exist_ok=True)
        write_json(path, settings)

    def _path(self, seed: int) -> str:
        return os.path.join(self.root, f"{seed}.npz")

    def get(self, seed: int) -> dict | None:
        """The recording of ``seed``, or None if it has not been recorded (or its file is damaged)."""
        try:
            with np.load(self._path(seed), allow_pickle=False) as z:
                ep = {k: z[k] for k in z.files if k != "attrs"}
                ep["attrs"] = json.loads(str(z["attrs"]))
        except (OSError, ValueError, KeyError):
            return None
        return ep

    def put(self, seed: int, ep: dict) -> None:
        tmp = self._path(seed) + ".partial.npz"
        arrays = {k: np.asarray(v) for k, v in ep.items() if k != "attrs"}
        np.savez(tmp, attrs=np.array(json.dumps(ep["attrs"])), **arrays)
        os.replace(tmp, self._path(seed))

    def clear(self) -> None:
        shutil.rmtree(self.root, ignore_errors=True)
