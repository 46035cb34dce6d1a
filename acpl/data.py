"""Episode store (zarr), training windows in a task frame, normalisation, augmentation.

An episode is stored once, in the world (robot-base) frame, at 10 Hz:

``T_world_tool``   (T, 4, 4)  tool pose (grasp site)
``T_world_afford`` (T, 4, 4)  the sub-task's affordance frame
``T_world_cmd``    (T, 4, 4)  commanded end-effector target (the action)
``gripper``        (T,)       measured closure 0..1
``gripper_cmd``    (T,)       commanded 0/1
``progress``       (T,)       linear 0 -> 1 over the sub-task
``success``        (T,)       optional: the sub-task's success predicate after each step's command
``afford/<site>``  (T, 4, 4)  every affordance frame in the scene
attributes: task, split, seed, success, p_world_tool_start, p_world_reference, and
the sub-task's declarations (``DECLARATIONS``).

A store is written to ``DIR.partial`` and renamed when complete, so a reader
never sees a half-written store.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field

import numpy as np
import zarr

from acpl import frames as F
from acpl.errors import InputError
from acpl.geometry import check_pose, invert_pose
from acpl.interface import CONTROL_PERIOD

S = F.StateLayout

ARRAYS = ("T_world_tool", "T_world_afford", "T_world_cmd", "gripper", "gripper_cmd", "progress")
#: Recorded beside ``ARRAYS`` when known (stores written before it lack it): (T,) arrays.
OPTIONAL_ARRAYS = ("success",)
#: Recorded beside ``ARRAYS``: ``afford/<site>`` (T, 4, 4), every affordance frame in the scene.
EXTRA_PREFIX = "afford/"
#: What a policy learns as its self-progress (``PolicyConfig.progress_label``): ``linear``, the
#: paper's elapsed fraction of the demonstration; ``done``, 0 until the demonstration's success
#: predicate first holds and 1 from then on (:func:`progress_labels`).
PROGRESS_LABELS = ("linear", "done")


@dataclass
class Episode:
    T_world_tool: np.ndarray
    T_world_afford: np.ndarray
    T_world_cmd: np.ndarray
    gripper: np.ndarray
    gripper_cmd: np.ndarray
    progress: np.ndarray
    p_world_tool_start: np.ndarray
    p_world_reference: np.ndarray
    attrs: dict
    extras: dict[str, np.ndarray] = field(default_factory=dict)  # afford/<site> poses (T, 4, 4)
    success: np.ndarray | None = None  # (T,) 0/1, the success predicate after each step; None: not recorded

    def __len__(self) -> int:
        return len(self.progress)

    def record(self) -> dict:
        """The episode as :func:`write_store` takes it: arrays by name, and ``attrs``."""
        out = {k: getattr(self, k) for k in ARRAYS}
        out.update({k: getattr(self, k) for k in OPTIONAL_ARRAYS if getattr(self, k) is not None})
        out.update(self.extras)
        out["attrs"] = {**self.attrs, "p_world_tool_start": self.p_world_tool_start.tolist(),
                        "p_world_reference": self.p_world_reference.tolist()}
        return out

    def anchor(self, frame: str) -> np.ndarray:
        """World point the oriented frames face (``frames.ANCHORED_FRAMES``)."""
        return F.frame_anchor(frame, self.p_world_tool_start, self.p_world_reference)


class DatasetError(InputError):
    """A dataset that is missing, empty, corrupt or of the wrong shape."""


def write_store(path: str, episodes: list[dict], summary: dict) -> None:
    """Write episodes (dicts of arrays + ``attrs``) to a zarr store at ``path``,
    and ``summary.json`` beside the arrays, atomically."""
    tmp = path.rstrip("/") + ".partial"
    shutil.rmtree(tmp, ignore_errors=True)
    root = zarr.open_group(os.path.join(tmp, "episodes.zarr"), mode="w")
    for i, ep in enumerate(episodes):
        g = root.create_group(f"{i:04d}")
        for key, value in ep.items():
            if key == "attrs":
                continue
            g.create_array(key.replace("/", "__"), data=np.asarray(value))
        g.attrs.update(ep["attrs"])
    root.attrs["episodes"] = len(episodes)
    with open(os.path.join(tmp, "summary.json"), "w") as f:
        json.dump(summary, f, indent=2)
    old = path.rstrip("/") + ".replaced"
    shutil.rmtree(old, ignore_errors=True)
    if os.path.exists(path):  # moved aside, not deleted, until the new store is in place
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)


def make_episode(arrays: dict[str, np.ndarray], attrs: dict, where: str) -> Episode:
    """An :class:`Episode` from its arrays (``ARRAYS``, plus any ``afford/<site>``
    poses), validated: shapes, at least two steps, proper poses. ``where`` names the
    episode in errors (for example ``"episode 0003 of 'data/cup'"``). Every reader of
    episodes (the zarr store, a LeRobot folder) builds them here."""
    arr = {k: np.asarray(arrays[k], dtype=np.float64) for k in ARRAYS + OPTIONAL_ARRAYS if k in arrays}
    missing = [k for k in ARRAYS if k not in arr]
    if missing:
        raise DatasetError(f"{where} lacks {', '.join(missing)}")
    if "success" in arr and not np.isin(arr["success"], (0.0, 1.0)).all():
        raise DatasetError(f"{where}: success must be 0 or 1 at every step")
    T = len(arr["progress"])
    extras = {k: np.asarray(v, dtype=np.float64) for k, v in arrays.items() if k.startswith(EXTRA_PREFIX)}
    for k, v in {**arr, **extras}.items():
        want = (T, 4, 4) if k.startswith("T_") or k.startswith(EXTRA_PREFIX) else (T,)
        if v.shape != want:
            raise DatasetError(f"{where}: {k} has shape {v.shape}, expected {want}")
    if T < 2:
        raise DatasetError(f"{where} has {T} steps; need at least 2")
    for k, v in {**arr, **extras}.items():
        if v.ndim == 3:
            try:
                check_pose(v, f"{where} {k}")
            except ValueError as e:
                raise DatasetError(str(e)) from e
    for k in ("p_world_tool_start", "p_world_reference"):
        if np.shape(attrs.get(k)) != (3,):
            raise DatasetError(f"{where}: attribute {k} must be 3 numbers, got {attrs.get(k)!r}")
    return Episode(
        **arr,
        p_world_tool_start=np.asarray(attrs["p_world_tool_start"], dtype=np.float64),
        p_world_reference=np.asarray(attrs["p_world_reference"], dtype=np.float64),
        attrs=dict(attrs),
        extras=extras,
    )


def load_store(path: str) -> list[Episode]:
    """Read every episode of a store written by :func:`write_store`, validated."""
    zpath = os.path.join(path, "episodes.zarr")
    if not os.path.isdir(zpath):
        raise DatasetError(f"no dataset at {path!r} (expected {zpath})")
    try:
        root = zarr.open_group(zpath, mode="r")
        names = sorted(root.group_keys())
    except Exception as e:  # zarr raises several types for damaged metadata
        raise DatasetError(f"dataset at {path!r} is corrupt: {e}") from e
    if not names:
        raise DatasetError(f"dataset at {path!r} holds no episodes")
    out = []
    for name in names:
        g = root[name]
        where = f"episode {name} of {path!r}"
        try:
            arrays = {k.replace("__", "/"): g[k][...] for k in g.array_keys()}
        except Exception as e:
            raise DatasetError(f"{where} is corrupt: {e}") from e
        out.append(make_episode(arrays, dict(g.attrs), where))
    return out


def window_indices(T: int, n_obs: int, horizon: int) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays (T, n_obs) and (T, horizon): for every step t, the observations
    t-n_obs+1..t and the actions t..t+horizon-1, clamped at the episode's ends
    (repeat first observation, repeat last action), as Diffusion Policy pads."""
    t = np.arange(T)[:, None]
    obs = np.clip(t + np.arange(-n_obs + 1, 1)[None], 0, T - 1)
    act = np.clip(t + np.arange(horizon)[None], 0, T - 1)
    return obs, act


def clocked(states: np.ndarray, seconds: np.ndarray) -> np.ndarray:
    """``states`` (..., n_obs, D) with the clock appended as their last entry
    (``StateLayout.CLOCK``): ``seconds`` (..., n_obs) since the sub-task began."""
    seconds = np.broadcast_to(np.asarray(seconds, dtype=np.float64), states.shape[:-1])
    return np.concatenate([states, seconds[..., None]], axis=-1)


def progress_labels(ep: Episode, kind: str = "linear") -> np.ndarray:
    """The self-progress (T,) a policy learns from ``ep`` (``PROGRESS_LABELS``): ``linear``
    is the recorded elapsed fraction; ``done`` is 0 before the step after which the
    sub-task's success predicate first held and 1 from that step on, so a policy
    that predicts it says whether the task is achieved, not how long it has run."""
    if kind not in PROGRESS_LABELS:
        raise InputError(f"progress label {kind!r} is not one of {', '.join(PROGRESS_LABELS)}")
    if kind == "linear":
        return ep.progress
    where = f"episode {ep.attrs.get('seed', '?')} of {ep.attrs.get('task', '?')}"
    if ep.success is None:
        raise DatasetError(f"{where} has no per-step success record (stores written before it existed): "
                           "collect the demonstrations again for progress_label 'done'")
    if not ep.success.any():
        raise DatasetError(f"{where} never succeeds: it cannot teach when the sub-task is done")
    return np.maximum.accumulate(ep.success)


#: What a recording declares about its sub-task (episode attributes, ``acpl collect`` writes them
#: from the :class:`acpl.sim.tasks.SubTask` fields of the same names; absent: false). ``afford_round``:
#: the affordance is round about its z-axis; ``afford_grasped``: it rides in the gripper once grasped;
#: ``mirror_symmetric``: the task is the same seen in a mirror through the plane its frame faces along.
DECLARATIONS = ("afford_round", "afford_grasped", "mirror_symmetric")
#: A setting that follows what the sub-task declares: ``acpl collect``'s held grasps (the
#: ``SubTask.held_turn``, ``held_tilt`` and ``held_depth`` ranges) and ``PolicyConfig.held_site`` and
#: ``tool_site`` (the recording's ``held_site`` and ``tool_site`` attributes, which ``acpl collect`` writes
#: from ``SubTask.held_site`` and ``SubTask.tool_site``).
DECLARED = "declared"
#: The sites a recording may declare (its attributes of these names).
SITE_SETTINGS = ("tool_site", "held_site")


def declared_site(episodes: list[Episode], setting: str = "held_site") -> str | None:
    """The site ``episodes`` declare for ``setting`` (``held_site`` or ``tool_site``: their attribute of
    that name; None where they carry none: a store recorded before it existed, or a robot's own recording
    that does not say)."""
    if setting not in SITE_SETTINGS:
        raise ValueError(f"setting {setting!r} is not one of {', '.join(SITE_SETTINGS)}")
    sites = {e.attrs.get(setting) for e in episodes}
    if len(sites) > 1:
        flag = "--" + setting.replace("_", "-")
        raise DatasetError(f"the episodes disagree on {setting} ({sorted(map(str, sites))}); record one sub-task "
                           f"per store, or choose with {flag}")
    return sites.pop() if sites else None


def episode_windows(ep: Episode, frame: str, n_obs: int, horizon: int,
                    clock: bool = False, progress_label: str = "linear",
                    round_afford: bool = False, hold_frame: bool = False,
                    tool_site: str | None = None, held_site: str | None = None) -> tuple[np.ndarray, np.ndarray]:
    """States (T, n_obs, D) and actions (T, horizon, 11) of every window in ``frame``;
    with ``clock`` the states end with each observation's time (:func:`clocked`); the
    actions' progress is :func:`progress_labels` of ``progress_label``; ``round_afford``:
    :func:`acpl.frames.encode_state`'s; ``hold_frame``: every window's frame is built on
    the affordance's first pose (:func:`acpl.frames.frame_pose`'s ``T_world_afford_start``);
    ``tool_site``: the states show this recorded site (``afford/<site>``, on the held object)
    in place of the tool, and the actions are its targets, the object held as it sat in the
    hand at each window's last observation (:func:`acpl.frames.site_targets`); ``held_site``:
    the states also show this recorded site (``encode_state``'s ``T_world_held``)."""
    oi, ai = window_indices(len(ep), n_obs, horizon)
    anchor = ep.anchor(frame)
    if anchor is not None:
        anchor = np.broadcast_to(anchor, (len(ep), 3))
    start = np.broadcast_to(ep.T_world_afford[0], (len(ep), 4, 4)) if hold_frame else None
    T_frame = F.frame_pose(frame, ep.T_world_tool[oi], ep.T_world_afford[oi], anchor, check=False,
                           T_world_afford_start=start)
    T_world_cmd = ep.T_world_cmd[ai]
    T_world_tool = ep.T_world_tool
    if tool_site is not None:
        T_world_site = site_track(ep, tool_site, "tool_site")
        T_tool_site = invert_pose(T_world_tool) @ T_world_site
        T_world_cmd = F.site_targets(T_world_cmd, T_tool_site[oi[:, -1]])
        T_world_tool = T_world_site
    T_world_held = None if held_site is None else site_track(ep, held_site, "held_site")[oi]
    states = F.encode_state(frame, T_frame, T_world_tool[oi], ep.T_world_afford[oi], ep.gripper[oi], check=False,
                            round_afford=round_afford, T_world_held=T_world_held)
    actions = F.encode_action(T_frame, T_world_cmd, ep.gripper_cmd[ai],
                               progress_labels(ep, progress_label)[ai], check=False)
    if clock:
        states = clocked(states, oi * CONTROL_PERIOD)
    return states, actions


def site_track(ep: Episode, site: str, setting: str = "tool_site") -> np.ndarray:
    """The recorded poses ``(T, 4, 4)`` of the site ``site`` (``afford/<site>``) in ``ep``;
    ``setting`` names the policy setting that asked for it, for the error."""
    key = EXTRA_PREFIX + site
    if key not in ep.extras:
        sites = ", ".join(k.removeprefix(EXTRA_PREFIX) for k in ep.extras) or "none"
        raise DatasetError(f"episode {ep.attrs.get('seed', '?')} of {ep.attrs.get('task', '?')!r} has no recorded "
                           f"site {site!r} ({setting}); its recorded sites: {sites}")
    return ep.extras[key]


def augment(states: np.ndarray, copies: int, sigma: float, rng: np.random.Generator,
            clock_warp: float = 0.0) -> np.ndarray:
    """Noisy copies of states (the authors' augmentation): Gaussian noise of ``sigma``
    on the tool position and both 6-D rotations; gripper and object position clean.
    ``clock_warp`` > 0 (states that end with the clock, :func:`clocked`): each noisy copy of
    a window also has its clock scaled by a factor drawn log-uniformly from
    [1 / (1 + clock_warp), 1 + clock_warp], one factor for the window's whole history, as if
    that demonstration had run slower or faster. Returns ``(copies + 1) * N`` states, the
    clean ones first."""
    if copies <= 0:
        return states
    noisy = np.repeat(states[None], copies, axis=0)
    noisy[..., S.POSES] += rng.normal(scale=sigma, size=noisy[..., S.POSES].shape)
    if clock_warp > 0:
        span = np.log1p(clock_warp)
        noisy[..., S.CLOCK] *= np.exp(rng.uniform(-span, span, size=noisy.shape[:2]))[..., None]
    return np.concatenate([states[None], noisy]).reshape(-1, *states.shape[1:])


#: A dimension whose training values span less than this is constant.
CONSTANT_SPAN = 1e-8


@dataclass
class Normaliser:
    """Min-max scaling to [-1, 1] per dimension. A constant dimension (span under
    ``CONSTANT_SPAN``) normalises to -1 and unnormalises to its constant whatever the
    network gives: in a z-up frame a vertical tool's rotation has entries that are
    exactly 0 in every demonstration, and a network's error there must not become
    an entry of the decoded rotation (a tilt of the tool)."""

    low: np.ndarray
    high: np.ndarray

    @classmethod
    def fit(cls, x: np.ndarray) -> "Normaliser":
        flat = x.reshape(-1, x.shape[-1])
        return cls(flat.min(0), flat.max(0))

    @classmethod
    def fit_bounded_state(cls, states: np.ndarray, min_position_span: float = 0.1,
                          clock: bool = False) -> "Normaliser":
        """States scaled by what they can take, not by what ten demonstrations showed.

        6-D rotation entries use their natural range [-1, 1] and the gripper [0, 1];
        positions use min-max with a span of at least ``min_position_span`` m.
        Min-max on a near-constant rotation entry (a tool that always starts facing
        the same way) turns a small change at test time into a value far outside
        [-1, 1]; measured in the reproduction report's coverage table. A clock
        (``clock``, the last entry) keeps min-max.
        """
        flat = states.reshape(-1, states.shape[-1])
        low, high = flat.min(0).copy(), flat.max(0).copy()
        n = flat.shape[-1] - int(clock)
        positions = [S.TOOL_POSITION] + ([S.AFFORD_POSITION] if n > S.AFFORD_POSITION.start else [])
        pos = np.concatenate([np.arange(n)[p] for p in positions])
        centre = (low[pos] + high[pos]) / 2
        half = np.maximum(high[pos] - low[pos], min_position_span) / 2
        low[pos], high[pos] = centre - half, centre + half
        low[S.ROTATIONS], high[S.ROTATIONS] = -1.0, 1.0
        low[S.GRIPPER], high[S.GRIPPER] = 0.0, 1.0
        return cls(low, high)

    def _scale(self) -> np.ndarray:
        span = self.high - self.low
        return np.where(span > CONSTANT_SPAN, span, 1.0)

    def normalise(self, x):
        return 2.0 * (x - self.low) / self._scale() - 1.0

    def unnormalise(self, y):
        x = (y + 1.0) / 2.0 * self._scale() + self.low
        return np.where(self.high - self.low > CONSTANT_SPAN, x, self.low)

    def to_dict(self) -> dict:
        return {"low": self.low.tolist(), "high": self.high.tolist()}

    @classmethod
    def from_dict(cls, d: dict) -> "Normaliser":
        return cls(np.asarray(d["low"]), np.asarray(d["high"]))
