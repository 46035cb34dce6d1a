"""A done detector: whether a sub-task is achieved, read from its state history, without the clock.

A policy's own progress (``PolicyConfig.progress_label`` ``linear``) learns the elapsed
fraction of a demonstration, and a policy that sees the clock reads it off the clock: a
sub-policy slower than its demonstrations (a push from an OOD placement, a pour that
starts from a policy's grasp) is declared done on time rather than on the task (docs/chains,
session 17). The detector here answers the hand-over's question from what the robot has
seen since the sub-task began, and from nothing else:

- every step's *features* are the tool's and the affordance's poses and the gripper, in
  the policy's frame built where the affordance stood when the sub-task began (so a lift
  is a height and a tilt a rotation, as ``PolicyConfig.hold_frame`` makes them), followed
  by their running minimum and maximum over the sub-task so far (what has happened: a
  pour that tilted, a cup that rose);
- a small network maps them to the probability that the sub-task's success predicate
  has held (the ``done`` label, :func:`acpl.data.progress_labels`), trained on the same
  demonstrations as the policy (each records the predicate at every step).

Layout of one step's features (:data:`POSE_FEATURES` entries, then their running min and max):
tool position (m, 3), tool rotation (6-D, 6), affordance position (m, 3), affordance
rotation (6-D, 6), gripper (0 open, 1 closed), all in the held frame. The detector is
stored beside a checkpoint as ``done.safetensors`` (weights and normaliser) and
``done.json`` (its settings); loading executes no code.
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass

import numpy as np
import torch
from safetensors.torch import load_file, save_file

from acpl import frames as F
from acpl.data import Episode, Normaliser, progress_labels
from acpl.errors import InputError, MissingError
from acpl.geometry import invert_pose, rotation_to_6d
from acpl.jsonio import write_json

#: Entries per step before the running min and max: tool position, tool rotation, affordance
#: position, affordance rotation, gripper.
POSE_FEATURES = 19
FEATURES = 3 * POSE_FEATURES
WEIGHTS, SETTINGS = "done.safetensors", "done.json"
DONE_FORMAT = "acpl-done-1"


@dataclass
class DoneConfig:
    """How a detector is built and trained. ``frame``: the policy's (its held start is the
    detector's frame); ``threshold``: the probability at which the sub-task counts as done."""

    frame: str = "oriented"
    # Chosen by leaving two of the ten even demonstrations out in turn (pour-tea, both pushes;
    # session 18): the hold-8 hand-over fires 1-11 steps after the predicate first holds on 27
    # of the 30 held-out demonstrations, early on 2, never on 1.
    hidden: int = 32
    steps: int = 2000
    lr: float = 1e-3
    weight_decay: float = 1e-2
    noise: float = 0.2  # Gaussian noise on the normalised features at every training step
    threshold: float = 0.5
    seed: int = 0

    def __post_init__(self) -> None:
        F.check_frame(self.frame)
        for name in ("hidden", "steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InputError(f"done detector {name} must be a whole number, at least 1, got {v!r}")
        if not 0.0 < self.threshold < 1.0:
            raise InputError(f"done detector threshold must lie strictly between 0 and 1, got {self.threshold!r}")
        if not self.noise >= 0:
            raise InputError(f"done detector noise must be 0 or more, got {self.noise!r}")
        if not self.lr > 0:
            raise InputError(f"done detector lr must be positive, got {self.lr!r}")


def step_features(frame: str, T_world_frame: np.ndarray, T_world_tool: np.ndarray, T_world_afford: np.ndarray,
                  gripper: np.ndarray) -> np.ndarray:
    """One step's pose features ``(..., POSE_FEATURES)`` in ``T_world_frame`` ``(..., 4, 4)``
    from poses ``(..., 4, 4)`` and the gripper ``(...)``."""
    T_frame_world = invert_pose(T_world_frame)
    T_frame_tool, T_frame_afford = T_frame_world @ T_world_tool, T_frame_world @ T_world_afford
    return np.concatenate([T_frame_tool[..., :3, 3], rotation_to_6d(T_frame_tool[..., :3, :3]),
                           T_frame_afford[..., :3, 3], rotation_to_6d(T_frame_afford[..., :3, :3]),
                           np.asarray(gripper, dtype=np.float64)[..., None]], axis=-1)


def held_frame(frame: str, T_world_tool: np.ndarray, T_world_afford: np.ndarray,
               p_world_anchor: np.ndarray | None) -> np.ndarray:
    """The detector's frame ``T_world_frame``: ``frame`` built on the sub-task's first
    observation (the tool and the affordance where they stood when it began) and held there."""
    return F.frame_pose(frame, T_world_tool[None], T_world_afford[None], p_world_anchor, check=False)


def running_features(x: np.ndarray) -> np.ndarray:
    """Pose features ``(T, POSE_FEATURES)`` of a segment's steps, followed by their running
    minimum and maximum from its first step: ``(T, FEATURES)``."""
    return np.concatenate([x, np.minimum.accumulate(x, axis=0), np.maximum.accumulate(x, axis=0)], axis=-1)


def episode_features(ep: Episode, frame: str) -> np.ndarray:
    """Features ``(T, FEATURES)`` of every step of a demonstration (see the module docstring)."""
    T_frame = held_frame(frame, ep.T_world_tool[0], ep.T_world_afford[0], ep.anchor(frame))
    return running_features(step_features(frame, T_frame, ep.T_world_tool, ep.T_world_afford, ep.gripper))


def _network(hidden: int) -> torch.nn.Module:
    return torch.nn.Sequential(torch.nn.Linear(FEATURES, hidden), torch.nn.SiLU(), torch.nn.Linear(hidden, hidden),
                               torch.nn.SiLU(), torch.nn.Linear(hidden, 1))


class DoneDetector:
    """P(the sub-task is done) from its features; :meth:`tracker` follows one segment."""

    def __init__(self, cfg: DoneConfig, norm: Normaliser, model: torch.nn.Module | None = None):
        self.cfg, self.norm = cfg, norm
        self.model = model if model is not None else _network(cfg.hidden)
        self.model.eval()

    @property
    def threshold(self) -> float:
        return self.cfg.threshold

    def probability(self, features: np.ndarray) -> np.ndarray:
        """``(..., FEATURES)`` -> ``(...)`` probabilities."""
        x = torch.as_tensor(self.norm.normalise(np.asarray(features)), dtype=torch.float32)
        with torch.no_grad():
            return torch.sigmoid(self.model(x)[..., 0]).double().numpy()

    def tracker(self, p_world_anchor: np.ndarray | None) -> "DoneTracker":
        return DoneTracker(self, p_world_anchor)

    def save(self, out: str) -> None:
        os.makedirs(out, exist_ok=True)
        tensors = {f"model.{k}": v.contiguous() for k, v in self.model.state_dict().items()}
        tensors.update({"norm.low": torch.as_tensor(self.norm.low), "norm.high": torch.as_tensor(self.norm.high)})
        tmp = os.path.join(out, WEIGHTS + ".tmp")
        save_file(tensors, tmp)
        write_json(os.path.join(out, SETTINGS), {"format": DONE_FORMAT, "config": asdict(self.cfg)})
        os.replace(tmp, os.path.join(out, WEIGHTS))


class DoneTracker:
    """One segment's running features: :meth:`update` after every observation returns P(done)."""

    def __init__(self, detector: DoneDetector, p_world_anchor: np.ndarray | None):
        self.detector, self.anchor = detector, p_world_anchor
        self.T_world_frame = None
        self.low = self.high = None

    def update(self, T_world_tool: np.ndarray, T_world_afford: np.ndarray, gripper: float) -> float:
        frame = self.detector.cfg.frame
        if self.T_world_frame is None:
            self.T_world_frame = held_frame(frame, T_world_tool, T_world_afford, self.anchor)
        x = step_features(frame, self.T_world_frame, T_world_tool, T_world_afford, np.float64(gripper))
        self.low = x if self.low is None else np.minimum(self.low, x)
        self.high = x if self.high is None else np.maximum(self.high, x)
        return float(self.detector.probability(np.concatenate([x, self.low, self.high])))


def fit(episodes: list[Episode], cfg: DoneConfig) -> DoneDetector:
    """Train a detector on demonstrations that record their success at every step."""
    if not episodes:
        raise InputError("a done detector needs at least one demonstration")
    X = np.concatenate([episode_features(ep, cfg.frame) for ep in episodes])
    y = np.concatenate([progress_labels(ep, "done") for ep in episodes])
    norm = Normaliser.fit(X)
    torch.manual_seed(cfg.seed)
    det = DoneDetector(cfg, norm)
    xt = torch.as_tensor(norm.normalise(X), dtype=torch.float32)
    yt = torch.as_tensor(y, dtype=torch.float32)
    opt = torch.optim.AdamW(det.model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    det.model.train()
    for _ in range(cfg.steps):
        x = xt + cfg.noise * torch.randn_like(xt) if cfg.noise > 0 else xt
        loss = torch.nn.functional.binary_cross_entropy_with_logits(det.model(x)[:, 0], yt)
        opt.zero_grad()
        loss.backward()
        opt.step()
    det.model.eval()
    det.final_loss = float(loss.detach())
    return det


def load_detector(path: str) -> DoneDetector:
    """The detector stored in checkpoint folder ``path`` (:class:`MissingError` if it has none)."""
    s_path, w_path = os.path.join(path, SETTINGS), os.path.join(path, WEIGHTS)
    if not (os.path.isfile(s_path) and os.path.isfile(w_path)):
        raise MissingError(f"{path!r} holds no done detector ({SETTINGS} and {WEIGHTS}); "
                           f"fit one with `acpl fit-done {path} DATA`")
    try:
        with open(s_path) as f:
            meta = json.load(f)
        if meta.get("format") != DONE_FORMAT:
            raise InputError(f"{s_path} is not a done detector (format {meta.get('format')!r}, expected {DONE_FORMAT})")
        cfg = DoneConfig(**meta["config"])
        tensors = load_file(w_path)
        model = _network(cfg.hidden)
        model.load_state_dict({k[len("model."):]: v for k, v in tensors.items() if k.startswith("model.")})
        norm = Normaliser(tensors["norm.low"].double().numpy(), tensors["norm.high"].double().numpy())
    except Exception as e:  # unreadable JSON, unknown settings, safetensors' own errors, weights of another shape
        raise InputError(f"{path!r}: the done detector cannot be read: {str(e).splitlines()[0]}") from None
    return DoneDetector(cfg, norm, model)
