"""State-based Diffusion Policy: training, checkpoints, prediction.

A checkpoint is a folder with ``model.safetensors`` (EMA weights), ``config.json``
(the :class:`PolicyConfig`, the frame, the normalisers, the progress threshold)
and, while training, ``train_state.safetensors`` + ``train_state.json`` to resume.
Loading never executes code: tensors from safetensors, the rest from JSON.

Samplers (``PolicyConfig.sampler``, :data:`SAMPLERS`): ``ddpm`` and ``ddim`` share one
training objective (noise prediction, ``train_timesteps`` steps); ``flow`` is trained as
a rectified flow (velocity prediction) on the same network and sampled with
``inference_steps`` Euler steps. A diffusion checkpoint may be sampled with ``ddpm`` or
``ddim``; a flow checkpoint only with ``flow``.
"""

from __future__ import annotations

import contextlib
import copy
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np
import torch
from diffusers import DDIMScheduler, DDPMScheduler
from safetensors.torch import load_file, save_file

from acpl import frames as F
from acpl.compute import machine, train_threads, use_threads
from acpl.errors import InputError, MissingError
from acpl.jsonio import write_json
from acpl.data import (DECLARED, PROGRESS_LABELS, SITE_SETTINGS, DatasetError, Episode, Normaliser, augment, declared_site,
                       episode_windows)
from acpl.backend import build as build_network, weights_version
from acpl.datasets import load_episodes
from acpl.done import SETTINGS as DONE_SETTINGS, DoneConfig, DoneDetector, fit as fit_detector, load_detector
from acpl.progress import progress_bar
from acpl.unet import ConditionalUnet1D

#: sampler -> the training objective it needs ("diffusion": noise prediction; "flow": velocity)
SAMPLERS = {"ddpm": "diffusion", "ddim": "diffusion", "flow": "flow"}
STATE_NORMS = ("minmax", "bounded")


#: Settings added (or whose default changed) after checkpoints and study records were
#: first written, and the value a record that does not name them was made with.
LEGACY_SETTINGS = {"clock": False, "lr": 1e-3, "progress_label": "linear", "plateau_restarts": 0, "round_afford": False,
                   "val_fraction": 0.2, "hold_frame": False, "tool_site": None,
                   "clock_warp": 0.0, "held_site": None, "temporal_ensemble": None, "mirror": False}
#: Settings that None leaves to the recording, and the episode attribute (``acpl.data.DECLARATIONS``,
#: the :class:`acpl.sim.tasks.SubTask` field of the same name) each then follows.
DECLARED_BY = {"round_afford": "afford_round", "hold_frame": "afford_grasped", "mirror": "mirror_symmetric"}
#: A final smoothed loss above this marks a run that stayed on the loss plateau: converged runs of
#: the default end at 0.006-0.03, plateaued ones at 0.05-0.12 and fail IND and OOD (docs/generalisation).
PLATEAU_LOSS = 0.05
#: When a run is checked for the plateau, as a fraction of its steps (``PolicyConfig.plateau_restarts``):
#: of 88 converged 3000-step runs (docs/generalisation) the loss fell below PLATEAU_LOSS by step
#: 2175 at the latest (seed 0's initialisation is the slow one: median step 1190 against 675-690
#: for seeds 1-2), and the two runs still above it at 3/4 never came down.
PLATEAU_CHECK = 0.75
#: How far apart the seeds of a run's restarts are.
RESTART_SEED_STEP = 7919
#: The hand-over level of a ``done`` progress label (0 before success, 1 after): more likely done than not.
DONE_THRESHOLD = 0.5


class PolicyConfigError(InputError):
    """A policy setting with a bad value."""


@dataclass
class PolicyConfig:
    """Every setting of a policy and its training. Defaults: DESIGN.md, except the
    CPU budget (model size, steps, batch), chosen in benchmarks/bench_policy.py. A sub-task
    that measured better with other settings names them in :mod:`acpl.recipes`, which
    ``acpl train`` applies (this class's defaults stay the same for every sub-task)."""

    frame: str = "oriented"
    n_obs: int = 3
    horizon: int = 16
    n_action_steps: int = 8
    #: temporal ensembling (ACT, Zhao et al. 2023): a chunk is predicted every ``n_action_steps``
    #: steps (1: every step, ACT's) and each executed action is the weighted mean of every stored
    #: chunk's prediction for that step, weights ``exp(-m i)`` with i = 0 the oldest prediction
    #: (ACT's m = 0.01; a negative m favours the newest). None: no ensembling, each chunk's first
    #: ``n_action_steps`` actions are executed as predicted (Diffusion Policy's)
    temporal_ensemble: float | None = None
    down_dims: tuple[int, ...] = (32, 64, 128)
    step_embed_dim: int = 32
    kernel: int = 5
    groups: int = 8
    train_timesteps: int = 50
    beta_schedule: str = "squaredcos_cap_v2"
    sampler: str = "ddpm"  # SAMPLERS; DDPM-50 is the reference (benchmarks/bench_policy.py, docs/sampling)
    inference_steps: int = 10  # ddim and flow (ddpm always takes train_timesteps)
    lr: float = 2e-3  # docs/generalisation: at 1e-3 some runs stay on a loss plateau near 0.1 (the clock's seed 0)
    weight_decay: float = 1e-6
    warmup_steps: int = 100
    steps: int = 3000  # docs/generalisation: 1500 left 5 of 21 runs unconverged (loss 0.11), failing IND and OOD
    batch_size: int = 64
    ema_power: float = 0.75
    state_norm: str = "minmax"  # "minmax" (Diffusion Policy) or "bounded" (Normaliser.fit_bounded_state)
    #: the network also sees the seconds since the sub-task began (``StateLayout.CLOCK``),
    #: held at the longest training episode's length: which phase of a sub-task a pose belongs to
    #: (docs/generalisation: without it the pour and the stir skip to their demonstrations' end)
    clock: bool = True
    #: the noisy copies' clocks run up to this much slower or faster (:func:`acpl.data.augment`), so
    #: the network reads a sub-task's phase from the poses as well as from the time: a policy that falls
    #: behind its demonstrations (a long push) otherwise acts as if the sub-task were further on
    #: (docs/generalisation, session 19). 0: none
    clock_warp: float = 0.0
    #: the training windows are learnt twice: as recorded and reflected through the frame's x-z plane
    #: (:func:`acpl.frames.mirrored`; y -> -y), for a task that is the same seen in that mirror, as a
    #: handle turned +a or -a from facing the robot is: the ten demonstrations then stand for twenty
    #: (docs/generalisation, session 35). True only in ``acpl.frames.MIRROR_FRAMES``. None (the default):
    #: what the recording declares (its episodes' ``mirror_symmetric``, which ``acpl collect`` writes from
    #: ``SubTask.mirror_symmetric``: the teapot's push) in a mirror frame, and false in any other frame
    mirror: bool | None = None
    #: what the action's self-progress entry learns (``acpl.data.PROGRESS_LABELS``): ``linear``,
    #: the paper's elapsed fraction of the demonstration, or ``done``, whether its success
    #: predicate has held yet (the hand-over then waits for the task, not the time)
    progress_label: str = "linear"
    #: the affordance is round about its z-axis (a rim, a saucer, a coaster: ``SubTask.afford_round``):
    #: the state shows its tilt and not its turn (:func:`acpl.frames.untwisted`). None (the default
    #: since session 15, docs/generalisation): what the recording declares (its episodes'
    #: ``afford_round``, which ``acpl collect`` writes from the sub-task), resolved when training
    #: starts (:func:`resolve_config`), so a checkpoint always holds true or false
    round_afford: bool | None = None
    #: the affordance frames stay where the affordance stood when the sub-task began instead of
    #: following it (:func:`acpl.frames.frame_pose`'s ``T_world_afford_start``): for an affordance
    #: that rides in the hand (``SubTask.afford_grasped``: the spoon's handle) the tool's height in a
    #: following frame never changes during the lift (docs/generalisation, session 16). None (the
    #: default): what the recording declares (``afford_grasped``), resolved when training starts
    hold_frame: bool | None = None
    #: a site on the held object (``"teapot/spout"``) that the state shows and the actions target in
    #: place of the grasp point (:mod:`acpl.frames`): a grasp that turned in the fingers then moves
    #: the hand and not the site. None: the grasp point, the paper's. ``"declared"`` (the default since
    #: session 37): what the recording declares (its episodes' ``tool_site``, written by ``acpl collect``
    #: from ``SubTask.tool_site``: the pour's spout), resolved when training starts. The recording must
    #: hold the site's track (``afford/<site>``) and the loop must see it (``Perception.site``)
    tool_site: str | None = DECLARED
    #: a site on the held object (``"teapot/spout"``) whose pose in the frame the state shows after
    #: the tool's, the affordance's and the gripper's (``StateLayout.HELD_DIM`` entries); the actions
    #: stay the hand's. A grasp that turned or slid in the fingers is then seen (docs/chains, session 20:
    #: the push's policy hands the pour a teapot held 2-14 mm shallower than its demonstrations).
    #: None: not shown, the paper's. ``"declared"`` (the default since session 21): what the recording
    #: declares (its episodes' ``held_site``, written by ``acpl collect`` from ``SubTask.held_site``: the
    #: stir's bowl), resolved when training starts. The recording must hold the site's track and the
    #: loop see it
    held_site: str | None = DECLARED
    noise_copies: int = 5
    noise_sigma: float = 0.01
    #: demonstrations held out to choose the hand-over threshold; 0: all train and the threshold comes from
    #: them (docs/generalisation: `even-all`, acpl's default since session 14)
    val_fraction: float = 0.0
    seed: int = 0
    #: times a run still above ``PLATEAU_LOSS`` at ``PLATEAU_CHECK`` of its steps starts again from
    #: a new initialisation (seed ``seed + RESTART_SEED_STEP * k``); 0 never (docs/generalisation)
    plateau_restarts: int = 1
    save_every: int = 500
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    @property
    def objective(self) -> str:
        """What the network is trained to predict: "diffusion" (noise) or "flow" (velocity)."""
        return SAMPLERS[self.sampler]

    def validate(self) -> "PolicyConfig":
        """Raise :class:`PolicyConfigError` naming the first bad setting."""
        F.check_frame(self.frame)
        if self.sampler not in SAMPLERS:
            raise PolicyConfigError(f"sampler {self.sampler!r} is not one of {', '.join(SAMPLERS)}")
        if self.state_norm not in STATE_NORMS:
            raise PolicyConfigError(f"state_norm must be one of {', '.join(STATE_NORMS)}, got {self.state_norm!r}")
        for key in ("n_obs", "horizon", "n_action_steps", "train_timesteps", "inference_steps", "steps", "batch_size",
                    "save_every"):
            if int(getattr(self, key)) < 1:
                raise PolicyConfigError(f"{key} must be at least 1, got {getattr(self, key)}")
        m = self.temporal_ensemble
        if m is not None and (isinstance(m, bool) or not isinstance(m, (int, float)) or not np.isfinite(m)):
            raise PolicyConfigError(f"temporal_ensemble must be null (off) or a finite number m (ACT's 0.01), got {m!r}")
        if self.n_action_steps > self.horizon:
            raise PolicyConfigError(f"n_action_steps ({self.n_action_steps}) exceeds the horizon ({self.horizon})")
        if self.sampler == "ddim" and self.inference_steps > self.train_timesteps:
            raise PolicyConfigError(f"ddim takes at most train_timesteps={self.train_timesteps} steps, "
                                    f"got inference_steps={self.inference_steps}")
        if not self.down_dims or any(int(d) % self.groups for d in self.down_dims):
            raise PolicyConfigError(f"down_dims {tuple(self.down_dims)} must be non-empty multiples of groups={self.groups}")
        if not self.lr > 0:
            raise PolicyConfigError(f"lr must be positive, got {self.lr}")
        if not isinstance(self.clock, bool):
            raise PolicyConfigError(f"clock must be true or false, got {self.clock!r}")
        if isinstance(self.clock_warp, bool) or not isinstance(self.clock_warp, (int, float)) or self.clock_warp < 0:
            raise PolicyConfigError(f"clock_warp must be a number >= 0, got {self.clock_warp!r}")
        if self.clock_warp > 0 and not (self.clock and self.noise_copies > 0):
            raise PolicyConfigError(f"clock_warp={self.clock_warp} warps the noisy copies' clocks: it needs clock true "
                                    f"and noise_copies >= 1 (got clock={self.clock}, noise_copies={self.noise_copies})")
        if self.mirror is True and self.frame not in F.MIRROR_FRAMES:
            raise PolicyConfigError(f"mirror reflects through the x-z plane of a frame that faces its anchor upright; "
                                    f"frame {self.frame!r} has none (choose one of {', '.join(F.MIRROR_FRAMES)})")
        for key in DECLARED_BY:
            if getattr(self, key) is not None and not isinstance(getattr(self, key), bool):
                raise PolicyConfigError(f"{key} must be true, false or null (the recording's own), "
                                        f"got {getattr(self, key)!r}")
        for key, null in (("tool_site", "the grasp point"), ("held_site", "none shown")):
            site = getattr(self, key)
            if site is not None and site != DECLARED and (not isinstance(site, str) or "/" not in site):
                raise PolicyConfigError(f"{key} must be null ({null}), {DECLARED!r} (the recording's own) or a site "
                                        f"named object/site such as 'teapot/spout', got {site!r}")
        if self.progress_label not in PROGRESS_LABELS:
            raise PolicyConfigError(f"progress_label {self.progress_label!r} is not one of {', '.join(PROGRESS_LABELS)}")
        if not 0.0 <= self.val_fraction < 1.0:
            raise PolicyConfigError(f"val_fraction must be in [0, 1), got {self.val_fraction}")
        if isinstance(self.plateau_restarts, bool) or not isinstance(self.plateau_restarts, int) or self.plateau_restarts < 0:
            raise PolicyConfigError(f"plateau_restarts must be a whole number >= 0, got {self.plateau_restarts!r}")
        return self

    def to_json(self) -> dict:
        d = asdict(self)
        d["down_dims"] = list(self.down_dims)
        return d

    @classmethod
    def check_names(cls, names, exclude: frozenset = frozenset()) -> None:
        """Raise :class:`PolicyConfigError` naming every one of ``names`` that is not a setting
        (or is one of ``exclude``, settings the caller chooses itself), and the valid ones."""
        known = {f.name for f in fields(cls)} - set(exclude)
        unknown = sorted(set(names) - known)
        if unknown:
            raise PolicyConfigError(f"unknown policy settings {unknown}; choose from {', '.join(sorted(known))}")

    @classmethod
    def from_json(cls, d: dict) -> "PolicyConfig":
        d = dict(d)
        d["down_dims"] = tuple(d["down_dims"])
        d.pop("threads", None)  # checkpoints before threads became a run setting (acpl.compute)
        d = {**LEGACY_SETTINGS, **d}
        cls.check_names(d)
        return cls(**d)


def _scheduler(cfg: PolicyConfig, kind: str | None = None):
    """The diffusers scheduler of a diffusion sampler (``ddpm`` or ``ddim``)."""
    kw = dict(num_train_timesteps=cfg.train_timesteps, beta_schedule=cfg.beta_schedule,
              clip_sample=True, prediction_type="epsilon")
    if (kind or cfg.sampler) == "ddim":
        # "trailing" starts sampling at t = T-1; the default spacing never does with few steps.
        return DDIMScheduler(**kw, timestep_spacing="trailing", set_alpha_to_one=True)
    return DDPMScheduler(**kw, variance_type="fixed_small")


#: The arm of episodes and checkpoints written before the arm was recorded.
LEGACY_ARM = "kitchen"
#: Format 2: ``oriented`` is the z-up frame and the start mode is stored (format 1 is read too).
CHECKPOINT_FORMAT = "acpl-policy-2"


class EMA:
    """Exponential moving average of weights with Diffusion Policy's warm-up:
    decay = 1 - (1 + step)^-power, capped at 0.9999."""

    def __init__(self, model: torch.nn.Module, power: float):
        self.model = copy.deepcopy(model).eval().requires_grad_(False)
        self.power, self.step = power, 0

    @torch.no_grad()
    def update(self, model: torch.nn.Module) -> None:
        self.step += 1
        decay = min(0.9999, max(0.0, 1.0 - (1.0 + self.step) ** -self.power))
        ema_params, params = list(self.model.parameters()), [p.detach() for p in model.parameters()]
        torch._foreach_mul_(ema_params, decay)  # the loop's mul_ and add_, on every tensor in one call each
        torch._foreach_add_(ema_params, params, alpha=1.0 - decay)
        for be, b in zip(self.model.buffers(), model.buffers()):
            be.copy_(b)


#: The site settings of a policy built without a recording behind it (a scripted or replayed policy, a
#: benchmark's network): no declared site to resolve, the grasp point as the tool and none shown.
NO_SITES: dict[str, None] = dict.fromkeys(SITE_SETTINGS)


def _check_resolved(cfg: PolicyConfig) -> None:
    """A PolicyConfigError where a site of ``cfg`` is still ``"declared"`` (:func:`resolve_config` not run)."""
    for key in SITE_SETTINGS:
        if getattr(cfg, key) == DECLARED:
            raise PolicyConfigError(f"{key} 'declared' takes the site a recording declares (resolve_config, which "
                                    f"train runs), so what the policy sees is not known yet; give {key}=None or a "
                                    "site to build a policy without a recording")


def state_dim(cfg: PolicyConfig) -> int:
    """Entries per observation a policy with ``cfg`` sees: its frame's state, a held site, the clock."""
    _check_resolved(cfg)
    return F.state_dim(cfg.frame, held=cfg.held_site is not None) + int(cfg.clock)


def windows_of(ep: Episode, cfg: PolicyConfig) -> tuple[np.ndarray, np.ndarray]:
    """One episode's states and actions as a policy with ``cfg`` (resolved) sees them."""
    _check_resolved(cfg)
    return episode_windows(ep, cfg.frame, cfg.n_obs, cfg.horizon, clock=cfg.clock, progress_label=cfg.progress_label,
                           round_afford=bool(cfg.round_afford), hold_frame=bool(cfg.hold_frame),
                           tool_site=cfg.tool_site, held_site=cfg.held_site)


def build_windows(episodes: list[Episode], cfg: PolicyConfig) -> tuple[np.ndarray, np.ndarray]:
    s, a = zip(*(windows_of(ep, cfg) for ep in episodes))
    return np.concatenate(s), np.concatenate(a)


def resolve_config(cfg: PolicyConfig, episodes: list[Episode]) -> PolicyConfig:
    """``cfg`` with the settings it leaves to the recording (``DECLARED_BY``) taken from
    ``episodes``: a ``round_afford`` of None becomes their ``afford_round`` attribute, a
    ``hold_frame`` of None their ``afford_grasped``, a ``mirror`` of None their ``mirror_symmetric``
    in a mirror frame and false in any other (false where they carry none: a store
    recorded before the attribute existed, or a robot's own recording that does not say); a
    ``held_site`` or ``tool_site`` of ``"declared"`` their attribute of that name
    (:func:`acpl.data.declared_site`)."""
    chosen = {key: declared_site(episodes, key) for key in SITE_SETTINGS if getattr(cfg, key) == DECLARED}
    for key, attr in DECLARED_BY.items():
        if getattr(cfg, key) is not None:
            continue
        declared = {bool(e.attrs.get(attr, False)) for e in episodes}
        if len(declared) > 1:
            flag = key.replace("_", "-")
            raise DatasetError(f"the episodes disagree on {attr} (what PolicyConfig.{key} follows); "
                               f"record one sub-task per store, or choose with --{flag} / --no-{flag}")
        chosen[key] = declared.pop() if declared else False
    if chosen.get("mirror") and cfg.frame not in F.MIRROR_FRAMES:  # a symmetry the frame cannot show
        chosen["mirror"] = False
    return replace(cfg, **chosen) if chosen else cfg


def training_data(dataset: str | list[Episode], cfg: PolicyConfig):
    """What a policy with ``cfg`` learns from: the successful episodes, their train /
    validation split, and the training windows with the noisy copies (states, actions),
    encoded with :func:`resolve_config` of ``cfg``.
    Returns ``(episodes, train_eps, val_eps, states, actions)``."""
    episodes = load_episodes(dataset) if isinstance(dataset, str) else dataset
    cfg = resolve_config(cfg, episodes)
    episodes = [e for e in episodes if e.attrs.get("success", True)]
    if not episodes:
        raise DatasetError("the dataset holds no successful episodes to learn from")
    train_eps, val_eps = split_episodes(episodes, cfg.val_fraction, cfg.seed)
    s_tr, a_tr = build_windows(train_eps, cfg)
    if cfg.mirror:  # resolved: true or false
        held = cfg.held_site is not None
        s_tr = np.concatenate([s_tr, F.mirrored(s_tr, "state", cfg.frame, held=held)])
        a_tr = np.concatenate([a_tr, F.mirrored(a_tr, "action", cfg.frame)])
    s_aug = augment(s_tr, cfg.noise_copies, cfg.noise_sigma, np.random.default_rng(cfg.seed), clock_warp=cfg.clock_warp)
    a_aug = np.concatenate([a_tr] * (cfg.noise_copies + 1))
    return episodes, train_eps, val_eps, s_aug, a_aug


def split_episodes(episodes: list[Episode], fraction: float, seed: int) -> tuple[list[Episode], list[Episode]]:
    """Train/validation split by episode (never by window). One episode gives no validation set."""
    n_val = int(round(len(episodes) * fraction)) if len(episodes) > 1 else 0
    order = np.random.default_rng(seed).permutation(len(episodes))
    val = [episodes[i] for i in order[:n_val]]
    return [episodes[i] for i in order[n_val:]], val


class DiffusionPolicy:
    """A trained (or training) policy in one task frame."""

    def __init__(self, cfg: PolicyConfig, state_norm: Normaliser, action_norm: Normaliser):
        self.cfg = cfg
        self.state_dim = state_dim(cfg)
        self.state_norm, self.action_norm = state_norm, action_norm
        self.model = ConditionalUnet1D(F.ACTION_DIM, cfg.n_obs * self.state_dim, cfg.down_dims,
                                       cfg.step_embed_dim, cfg.kernel, cfg.groups)
        self.progress_threshold = 0.9
        self.task: str | None = None
        self.start_mode = "home"  # how the demonstrations started (acpl.sim.tasks.START_MODES)
        self.arm = LEGACY_ARM  # the arm's joint gains they were recorded with (acpl.sim.scene.ARM_GAINS)
        #: whether its sub-task is done, from the state history without the clock (acpl.done); None: not fitted
        self.done_detector: DoneDetector | None = None
        self._schedulers: dict = {}  # sampler -> diffusers scheduler, built once
        #: where the network runs when it samples (:mod:`acpl.backend`: auto, onnx, jit, eager)
        self.backend = "auto"
        self._networks: dict = {}  # (id(model), batch, backend) -> (network, backend built, weights version)

    def network(self, batch: int):
        """The network to sample with at ``batch``, built once on :attr:`backend` (:func:`acpl.backend.build`).
        A trace shares the module's weights; an exported graph copies them, so it is built anew
        when the module has changed in place since (:func:`acpl.backend.weights_version`), and a
        new :attr:`model` is built anew on any backend."""
        return self._network(batch)[0]

    def network_backend(self, batch: int = 1) -> str:
        """The backend :meth:`network` runs on at ``batch``: onnx, jit or eager (after any fall-back)."""
        return self._network(batch)[1]

    def _network(self, batch: int) -> tuple:
        key = (id(self.model), batch, self.backend)
        hit = self._networks.get(key)
        # only an exported graph holds a copy of the weights: the trace and the module follow them
        if hit is None or (hit[1] == "onnx" and hit[2] != weights_version(self.model)):
            example = (torch.zeros(batch, self.cfg.horizon, F.ACTION_DIM), torch.zeros(batch),
                       torch.zeros(batch, self.cfg.n_obs * self.state_dim))
            net, built = build_network(self.model, example, self.backend)
            hit = (net, built, weights_version(self.model))
            self._networks = {k: v for k, v in self._networks.items() if k[0] == key[0]}
            self._networks[key] = hit
        return hit

    # ---- inference -----------------------------------------------------------------
    def check_sampler(self, sampler: str) -> str:
        """``sampler`` if this checkpoint's training objective supports it, else a PolicyConfigError."""
        if sampler not in SAMPLERS:
            raise PolicyConfigError(f"sampler {sampler!r} is not one of {', '.join(SAMPLERS)}")
        if SAMPLERS[sampler] != self.cfg.objective:
            able = [k for k, o in SAMPLERS.items() if o == self.cfg.objective]
            raise PolicyConfigError(f"this policy was trained for {self.cfg.objective} ({self.cfg.sampler}); "
                                    f"it samples with {', '.join(able)}, not {sampler!r}")
        return sampler

    @torch.inference_mode()
    def predict(self, states: np.ndarray, seed: int | None = None, sampler: str | None = None,
                steps: int | None = None) -> np.ndarray:
        """Action chunk ``(horizon, 11)`` in the frame from states ``(n_obs, D)``
        (or a batch ``(B, n_obs, D)`` -> ``(B, horizon, 11)``). ``sampler`` and ``steps``
        override the config's (``steps`` is ignored by ``ddpm``, which takes every step)."""
        states = np.asarray(states, dtype=np.float64)
        single = states.ndim == 2
        if single:
            states = states[None]
        if states.shape[1:] != (self.cfg.n_obs, self.state_dim):
            raise InputError(f"states must be (n_obs={self.cfg.n_obs}, {self.state_dim}), got {states.shape[1:]}")
        sampler = self.check_sampler(sampler or self.cfg.sampler)
        if self.cfg.clock:  # past the longest demonstration the clock stands still
            states = states.copy()
            c = F.StateLayout.CLOCK
            states[..., c] = np.clip(states[..., c], self.state_norm.low[c], self.state_norm.high[c])
        cond = torch.as_tensor(self.state_norm.normalise(states), dtype=torch.float32).flatten(1)
        gen = torch.Generator().manual_seed(seed) if seed is not None else None
        x = torch.randn((len(states), self.cfg.horizon, F.ACTION_DIM), generator=gen)
        if self.model.training:  # eval() walks every submodule: about as long as a 1-step sample
            self.model.eval()
        net = self.network(len(states))
        if sampler == "flow":
            x = _flow_sample(net, x, cond, steps or self.cfg.inference_steps, self.cfg.train_timesteps)
        else:
            sched = self._schedulers.get(sampler)
            if sched is None:
                sched = self._schedulers[sampler] = _scheduler(self.cfg, sampler)
            sched.set_timesteps(self.cfg.train_timesteps if sampler == "ddpm" else (steps or self.cfg.inference_steps))
            for t in sched.timesteps:
                eps = net(x, t.expand(len(x)).float(), cond)
                x = sched.step(eps, t, x, generator=gen).prev_sample
        out = self.action_norm.unnormalise(x.double().numpy())
        return out[0] if single else out

    # ---- persistence ---------------------------------------------------------------
    def config_json(self) -> dict:
        return {
            "format": CHECKPOINT_FORMAT,
            "policy": self.cfg.to_json(),
            "state_dim": self.state_dim,
            "action_dim": F.ACTION_DIM,
            "state_norm": self.state_norm.to_dict(),
            "action_norm": self.action_norm.to_dict(),
            "progress_threshold": self.progress_threshold,
            "task": self.task,
            "start_mode": self.start_mode,
            "arm": self.arm,
        }

    def save(self, out: str) -> None:
        os.makedirs(out, exist_ok=True)
        tmp = os.path.join(out, "model.safetensors.tmp")
        save_file({k: v.contiguous() for k, v in self.model.state_dict().items()}, tmp)
        write_json(os.path.join(out, "config.json"), self.config_json())
        os.replace(tmp, os.path.join(out, "model.safetensors"))


def load(path: str, unfinished: bool = False) -> DiffusionPolicy:
    """Load a checkpoint folder written by :func:`train` (safetensors + JSON only).

    A training saves a loadable snapshot every ``save_every`` steps so that it can resume; a
    folder whose training stopped before its last step is refused (its weights are that step's
    and its progress threshold was never measured) unless ``unfinished`` is True."""
    cfg_path, w_path = os.path.join(path, "config.json"), os.path.join(path, "model.safetensors")
    if not (os.path.isfile(cfg_path) and os.path.isfile(w_path)):
        raise MissingError(f"no checkpoint at {path!r} (needs config.json and model.safetensors)")
    try:
        with open(cfg_path) as f:
            meta = json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"{cfg_path} is not a readable checkpoint config: {e}") from None
    if not isinstance(meta, dict):
        raise InputError(f"{cfg_path} is not a checkpoint config (a JSON object), got {type(meta).__name__}")
    missing = [k for k in ("format", "policy", "state_norm", "action_norm") if k not in meta]
    if missing:
        raise InputError(f"{cfg_path} is not a complete checkpoint config: it has no {', '.join(missing)}")
    fmt = meta.get("format")
    if fmt not in ("acpl-policy-1", CHECKPOINT_FORMAT):
        raise InputError(f"{cfg_path} is not an acpl policy config (format {fmt!r}; "
                         f"readable: acpl-policy-1, {CHECKPOINT_FORMAT})")
    cfg = PolicyConfig.from_json(meta["policy"])
    done = _steps_done(path)
    if not unfinished and done is not None and done < cfg.steps:
        raise InputError(f"{path} holds a training stopped at step {done} of {cfg.steps}: its weights are step {done}'s "
                         f"and its progress threshold was never measured. Run the same training again with this "
                         f"--out to finish it (it resumes from step {done}), or load it with unfinished=True")
    if fmt == "acpl-policy-1" and cfg.frame == "oriented":
        cfg.frame = "oriented-alg1"  # format 1's "oriented" was Algorithm 1's minimal rotation
    policy = DiffusionPolicy(cfg, Normaliser.from_dict(meta["state_norm"]), Normaliser.from_dict(meta["action_norm"]))
    try:
        policy.model.load_state_dict(load_file(w_path))
    except Exception as e:  # safetensors' own errors, or weights of another shape
        raise InputError(f"{w_path} does not hold this policy's weights (truncated, corrupt or another network): "
                         f"{str(e).splitlines()[0]}") from None
    policy.progress_threshold = float(meta.get("progress_threshold", 0.9))
    policy.task = meta.get("task")
    policy.start_mode = meta.get("start_mode", "home")
    policy.arm = meta.get("arm", LEGACY_ARM)
    policy.done_detector = load_detector(path) if os.path.isfile(os.path.join(path, DONE_SETTINGS)) else None
    policy.model.eval()
    return policy


def _steps_done(path: str) -> int | None:
    """The steps a checkpoint folder's training had done at its last save (``train_state.json``),
    None where the folder keeps no training state."""
    state = os.path.join(path, "train_state.json")
    if not os.path.isfile(state):
        return None
    try:
        with open(state) as f:
            return int(json.load(f)["step"])
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError, ValueError) as e:
        raise InputError(f"{state} is not a readable training state: {e}") from None


# ---- training ----------------------------------------------------------------------
def optimiser(model: torch.nn.Module, cfg: PolicyConfig) -> torch.optim.AdamW:
    """The policy's AdamW (``cfg.lr``, ``cfg.weight_decay``). PyTorch's ``fused=True`` form measured 3 ms a step
    against 11 on one core (session 38), but it rounds differently, so a training would no longer reproduce the
    stored checkpoints tensor for tensor: not used until a retraining shows the same success."""
    return torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)


def optimise(opt, ema: EMA, model: torch.nn.Module, loss: torch.Tensor, running: float | None) -> float:
    """One optimiser step on ``loss`` and the EMA update; returns the smoothed loss the
    progress bar shows (``running`` before this step, None at the first)."""
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()
    ema.update(model)
    return loss.item() if running is None else 0.98 * running + 0.02 * loss.item()


def _lr_factor(step: int, cfg: PolicyConfig) -> float:
    if step < cfg.warmup_steps:
        return (step + 1) / cfg.warmup_steps
    p = (step - cfg.warmup_steps) / max(1, cfg.steps - cfg.warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * min(1.0, p)))


def _diffusion_loss(model, sched, states_n, actions_n, gen) -> torch.Tensor:
    """DDPM's loss: the noise added at a random step, predicted from the noisy chunk."""
    noise = torch.randn(actions_n.shape, generator=gen)
    t = torch.randint(0, sched.config.num_train_timesteps, (len(actions_n),), generator=gen)
    noisy = sched.add_noise(actions_n, noise, t)
    return torch.nn.functional.mse_loss(model(noisy, t, states_n.flatten(1)), noise)


def _flow_loss(model, time_scale: int, states_n, actions_n, gen) -> torch.Tensor:
    """Rectified flow's loss: on the straight line x_t = (1 - t) z + t a from noise z to
    the action chunk a, the velocity a - z, predicted from x_t at t ~ U[0, 1] (the
    network sees t * time_scale, the range of the diffusion steps)."""
    z = torch.randn(actions_n.shape, generator=gen)
    t = torch.rand((len(actions_n), 1, 1), generator=gen)
    x_t = (1.0 - t) * z + t * actions_n
    return torch.nn.functional.mse_loss(model(x_t, t.flatten() * time_scale, states_n.flatten(1)), actions_n - z)


def _flow_sample(model, z: torch.Tensor, cond: torch.Tensor, steps: int, time_scale: int) -> torch.Tensor:
    """Integrate the learned velocity from noise ``z`` (t = 0) to a chunk (t = 1) in
    ``steps`` Euler steps; clipped to the normalised range [-1, 1] as DDPM's samples are."""
    x, dt = z, 1.0 / steps
    for k in range(steps):
        t = torch.full((len(x),), k * dt * time_scale)
        x = x + dt * model(x, t, cond)
    return x.clamp(-1.0, 1.0)


def _loss(cfg: PolicyConfig, model, sched, states_n, actions_n, gen) -> torch.Tensor:
    """The training loss of the config's objective."""
    if cfg.objective == "flow":
        return _flow_loss(model, cfg.train_timesteps, states_n, actions_n, gen)
    return _diffusion_loss(model, sched, states_n, actions_n, gen)


def train(dataset: str | list[Episode], cfg: PolicyConfig, out: str, progress: bool = True,
          threads: int | None = None) -> dict:
    """Train a policy on a store (or episodes) and write a checkpoint to ``out``.

    Resumable: a rerun with the same ``out`` continues from the last saved step. One
    process at a time: a second training into the same ``out`` is refused while the
    first runs (a lock the system releases when its process ends, however it ends).
    ``threads``: torch's CPU threads (default: :func:`acpl.compute.train_threads`).
    Returns the training history (losses per logged step).
    """
    cfg.validate()
    use_threads(threads if threads is not None else train_threads())
    episodes = load_episodes(dataset) if isinstance(dataset, str) else dataset
    cfg = resolve_config(cfg, episodes)
    data = training_data(episodes, cfg)
    with exclusive(out):
        return _train(data, cfg, out, progress)


@contextlib.contextmanager
def exclusive(out: str):
    """Hold ``out/.lock`` for the duration; refuse if another process holds it."""
    import fcntl

    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, ".lock"), "a+") as f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            raise InputError(f"{out} is being trained by another process ({f.read().strip() or 'unknown'}); "
                             f"wait for it or choose another --out") from None
        f.truncate(0)
        f.write(f"pid {os.getpid()}")
        f.flush()
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _train(data: tuple, cfg: PolicyConfig, out: str, progress: bool) -> dict:
    episodes, train_eps, val_eps, s_aug, a_aug = data
    state_norm = Normaliser.fit(s_aug) if cfg.state_norm == "minmax" else Normaliser.fit_bounded_state(s_aug, clock=cfg.clock)
    action_norm = Normaliser.fit(a_aug)
    S = torch.as_tensor(state_norm.normalise(s_aug), dtype=torch.float32)
    A = torch.as_tensor(action_norm.normalise(a_aug), dtype=torch.float32)
    val = None
    if val_eps:
        s_va, a_va = build_windows(val_eps, cfg)
        val = (torch.as_tensor(state_norm.normalise(s_va), dtype=torch.float32),
               torch.as_tensor(action_norm.normalise(a_va), dtype=torch.float32))
    restarts: list[dict] = []
    while True:  # once, or again from a new initialisation while a plateau restart is due
        history = _train_attempt(episodes, val_eps or train_eps, cfg, out, progress, state_norm, action_norm, S, A, val,
                                 restarts)
        if history is not None:
            _fit_done(cfg, out, train_eps, history)
            write_json(os.path.join(out, "history.json"), history)
            return history


def _train_attempt(episodes, threshold_eps, cfg: PolicyConfig, out: str, progress: bool, state_norm, action_norm,
                   S, A, val, restarts: list[dict]) -> dict | None:
    """One run from the initialisation of seed ``cfg.seed + RESTART_SEED_STEP * len(restarts)``
    (or from the saved state); returns the history when finished, or None after recording a
    restart in ``restarts`` (the loss still above ``PLATEAU_LOSS`` at ``PLATEAU_CHECK`` of the steps). The
    progress threshold comes from ``threshold_eps`` (the held-out episodes, else the training ones)."""
    seed = cfg.seed + RESTART_SEED_STEP * len(restarts)
    torch.manual_seed(seed)  # before the network is built, so its initial weights follow the seed
    policy = DiffusionPolicy(cfg, state_norm, action_norm)
    policy.backend = "jit"  # its weights change every step and it samples only for the threshold: no export
    policy.task = episodes[0].attrs.get("task")
    for attr, default, what in (("start_mode", "home", "start modes"), ("arm", LEGACY_ARM, "arms")):
        values = {e.attrs.get(attr, default) for e in episodes}
        if len(values) > 1:
            raise DatasetError(f"the episodes mix {what} {sorted(values)}; train on one")
        setattr(policy, attr, values.pop())

    model = policy.model
    opt = optimiser(model, cfg)
    sched = _scheduler(cfg, "ddpm")
    ema = EMA(model, cfg.ema_power)
    history = {"step": [], "train_loss": [], "val_step": [], "val_loss": [], "restarts": restarts, "seed": seed}
    start = 0
    running = None
    # one generator draws every batch and every noise sample; its state is saved with the weights, so a
    # resumed run continues bit for bit as the uninterrupted one would have
    gen = torch.Generator().manual_seed(seed * 1_000_003)
    state_path = os.path.join(out, "train_state.safetensors")
    if os.path.isfile(state_path):
        start, history, running = _load_train_state(out, model, ema, opt, cfg, gen)
        restarts[:] = history.setdefault("restarts", [])
        seed = history.setdefault("seed", cfg.seed)  # the attempt the saved state belongs to
    check = int(cfg.steps * PLATEAU_CHECK) if len(restarts) < cfg.plateau_restarts else None
    bar = progress_bar(range(start, cfg.steps), desc=f"train {cfg.frame}", enabled=progress, initial=start, total=cfg.steps)
    t0 = time.perf_counter()
    for step in bar:
        for group in opt.param_groups:
            group["lr"] = cfg.lr * _lr_factor(step, cfg)
        idx = torch.randint(0, len(S), (cfg.batch_size,), generator=gen)
        model.train()
        loss = _loss(cfg, model, sched, S[idx], A[idx], gen)
        running = optimise(opt, ema, model, loss, running)
        if step % 25 == 0 or step == cfg.steps - 1:
            history["step"].append(step)
            history["train_loss"].append(float(loss.item()))
        if val is not None and (step % 250 == 0 or step == cfg.steps - 1):
            with torch.no_grad():
                vgen = torch.Generator().manual_seed(123)
                vl = _loss(cfg, ema.model, sched, *val, vgen).item()
            history["val_step"].append(step)
            history["val_loss"].append(vl)
        bar.set_postfix(loss=f"{running:.4f}")
        if check is not None and step + 1 == check and running > PLATEAU_LOSS:
            restarts.append({"seed": seed, "step": step + 1, "loss": running})
            bar.close()
            for name in ("train_state.safetensors", "train_state.json"):  # the next attempt starts afresh
                if os.path.isfile(os.path.join(out, name)):
                    os.remove(os.path.join(out, name))
            return None
        if (step + 1) % cfg.save_every == 0 or step == cfg.steps - 1:
            _save_train_state(out, step + 1, model, ema, opt, gen, running, history, policy, cfg)
    history["seconds"] = time.perf_counter() - t0
    history["machine"] = machine()
    history["resumed_at"] = start  # steps already done when this call began (0: a fresh run)
    if running is not None:  # the smoothed loss the progress bar showed last
        history["final_loss"] = running
        history["plateau"] = bool(running > PLATEAU_LOSS)
    policy.model = ema.model
    # with no episode held out, the threshold comes from the training episodes (a looser check)
    policy.progress_threshold = progress_threshold(policy, threshold_eps)
    policy.save(out)
    write_json(os.path.join(out, "history.json"), history)
    return history


def _fit_done(pcfg: PolicyConfig, out: str, episodes: list[Episode], history: dict) -> DoneDetector | None:
    """Fit the done detector of the checkpoint at ``out`` (trained with ``pcfg``) on its training episodes and save it
    there, for as many steps as the policy trained (at most ``DoneConfig.steps``), and note it in
    ``history``; skipped (None, and said so) on demonstrations that do not record their success
    at every step (stores written before that)."""
    if any(e.success is None for e in episodes):
        history["done_detector"] = "not fitted: the demonstrations record no per-step success"
        return None
    cfg = DoneConfig(frame=pcfg.frame, steps=min(DoneConfig.steps, pcfg.steps), seed=pcfg.seed)
    det = fit_detector(episodes, cfg)
    det.save(out)
    history["done_detector"] = {"steps": cfg.steps, "final_loss": det.final_loss}
    return det


def fit_done(checkpoint: str, dataset: str | list[Episode]) -> DoneDetector:
    """Fit the done detector of an existing checkpoint on the episodes it trained on (the
    same split of ``dataset`` as :func:`train` made) and save it beside the checkpoint."""
    policy = load(checkpoint)
    _, train_eps, _, _, _ = training_data(dataset, policy.cfg)
    history: dict = {}
    det = _fit_done(policy.cfg, checkpoint, train_eps, history)
    if det is None:
        raise DatasetError(f"{dataset!r}: {history['done_detector']}; collect the demonstrations again")
    return det


def progress_threshold(policy: DiffusionPolicy, episodes: list[Episode]) -> float:
    """Progress level that marks a sub-task as done, from held-out episodes (or the
    training episodes when ``val_fraction`` is 0): the policy's predicted progress on
    their last windows, less a margin, in [0.8, 0.94] (the authors' range). A ``done``
    label is 0 or 1: its level is :data:`DONE_THRESHOLD`."""
    if policy.cfg.progress_label == "done":
        return DONE_THRESHOLD
    finals = []
    for ep in episodes:
        cfg = policy.cfg
        s, _ = windows_of(ep, cfg)
        finals.append(policy.predict(s[-1], seed=0)[:, F.ActionLayout.PROGRESS].max())
    return float(np.clip(np.min(finals) - 0.05, 0.8, 0.94))


def _save_train_state(out, step, model, ema, opt, gen, running, history, policy, cfg) -> None:
    os.makedirs(out, exist_ok=True)
    tensors = {f"model.{k}": v.contiguous() for k, v in model.state_dict().items()}
    tensors.update({f"ema.{k}": v.contiguous() for k, v in ema.model.state_dict().items()})
    opt_state = opt.state_dict()
    for i, st in opt_state["state"].items():
        for k, v in st.items():
            if torch.is_tensor(v):
                tensors[f"opt.{i}.{k}"] = v.contiguous()
    tensors["generator"] = gen.get_state()
    tmp = os.path.join(out, "train_state.safetensors.tmp")
    save_file(tensors, tmp)
    meta = {"step": step, "ema_step": ema.step, "running_loss": running, "history": history, "config": cfg.to_json()}
    write_json(os.path.join(out, "train_state.json"), meta)
    os.replace(tmp, os.path.join(out, "train_state.safetensors"))
    policy_snapshot = DiffusionPolicy(cfg, policy.state_norm, policy.action_norm)
    policy_snapshot.model = ema.model
    policy_snapshot.task = policy.task
    policy_snapshot.start_mode, policy_snapshot.arm = policy.start_mode, policy.arm
    policy_snapshot.save(out)


def _load_train_state(out, model, ema, opt, cfg, gen) -> tuple[int, dict, float | None]:
    """Restore a run saved by :func:`_save_train_state` into the model, EMA, optimiser and generator;
    returns (steps done, history, smoothed loss)."""
    with open(os.path.join(out, "train_state.json")) as f:
        meta = json.load(f)
    if meta["config"] != cfg.to_json():
        raise InputError(f"{out} holds a run with another configuration; use a new --out or the same settings")
    t = load_file(os.path.join(out, "train_state.safetensors"))
    model.load_state_dict({k[6:]: v for k, v in t.items() if k.startswith("model.")})
    ema.model.load_state_dict({k[4:]: v for k, v in t.items() if k.startswith("ema.")})
    ema.step = meta["ema_step"]
    # Rebuild AdamW's per-parameter state from the flat tensors.
    sd = opt.state_dict()
    state: dict = {}
    for k, v in t.items():
        if k.startswith("opt."):
            _, i, name = k.split(".", 2)
            state.setdefault(int(i), {})[name] = v
    sd["state"] = state
    opt.load_state_dict(sd)
    if "generator" in t:
        gen.set_state(t["generator"])
    else:  # saved before the generator's state was: the old reseeding
        gen.manual_seed(cfg.seed * 1_000_003 + int(meta["step"]))
    return int(meta["step"]), meta["history"], meta.get("running_loss")
