"""``acpl study``: variants x sub-tasks x training seeds, each evaluated IND and OOD.

A study measures every variant the same way: the same demonstrations (one store
per sub-task and start mode, shared by every frame), the same training seeds and
the same evaluation seeds. A variant is a frame, a start mode and overrides of
:class:`acpl.policy.PolicyConfig`. The config is JSON::

    {"tasks": ["place-cup-on-saucer", "rotate-grasp-cup"],
     "seeds": [0, 1, 2], "episodes": 20, "eval_seed": 1000, "demos": 10,
     "variants": [
        {"name": "paper", "frame": "oriented-alg1", "start": "home",
         "description": "Algorithm 1, the tool starts at home (the paper's setting)"},
        {"name": "default", "frame": "oriented", "start": "approach"},
        {"name": "steps-3000", "frame": "oriented", "start": "approach", "policy": {"steps": 3000}},
        {"name": "ddim-10", "checkpoints": "steps-3000", "policy": {"sampler": "ddim", "inference_steps": 10}}]}

A variant with ``checkpoints`` evaluates another variant's trained policies (same
frame and start) with other inference settings (:data:`INFERENCE_SETTINGS`): the
samplers are compared on the very same networks and evaluation seeds.

Layout of ``--out DIR``::

    config.json                            the study's config (a variant's name stands for its settings)
    data/START/TASK/                       the demonstrations, shared by every frame
    checkpoints/VARIANT/TASK/sSEED/        one policy per variant, sub-task and training seed
    cells/VARIANT/TASK/sSEED-SPLIT.json    one evaluation cell (small JSON: commit these)
    study.json  study.md  study.png        pooled over seeds: Wilson intervals, per-seed spread
    chains/RUN/COMPOSITION/sSEED-SPLIT.json  one chained-composition cell (the ``chains`` stage)
    chains.md                              compositions pooled over seeds, per hand-over rule
    transfer.md  moving-base.png           variants on held-out object instances or a moving base beside the
                                           same policies in the nominal setting (Figs. 9 and 10)
    fig3.md  fig3.png                      variants trained on a Fig. 3 training set beside the same settings
                                           trained on the object rotated in place (``fig3_groups``)
    fig6b.md  fig6b.png                    success against the number of demonstrations, for variants that
                                           differ only in ``demos`` (``groups_along``)
    paired-A-vs-B.md  paired-A-vs-B.json   two variants episode by episode (``acpl study --paired A B``)

The optional ``chains`` stage chains a variant's sub-policies (``acpl.chain``) on the
config's compositions whose sub-tasks the study has, once its cells are trained::

    "chains": {"compositions": ["cup-rearrangement"], "episodes": 25,
               "runs": [{"variant": "default"}, {"variant": "default", "hold": 8},
                        {"variant": "default", "handover": "oracle"}]}

A run is a variant and a hand-over rule (:class:`acpl.chain.Handover`); its name is
the variant's, with ``+hold8`` or ``+oracle`` (and ``+aruco`` for a run whose ``perception`` is
ArUco tracking, ``acpl.chain.make_env``) unless it gives its own ``name``. A run
that gives no ``hold`` is the paper's rule (``PAPER_HOLD``, as every run measured before
the library's default became ``DEFAULT_HOLD``), so a config's cells keep their meaning.

Every cell that exists is reused, so a stopped study resumes and a study grows by
adding variants. Cells run in parallel processes (one thread each).
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from acpl import frames as F
from acpl.chain import PAPER_HOLD
from acpl.collect import held_depths, held_tilts, held_turns, spread_quantiles
from acpl.sim.base import BaseSway
from acpl.sim.instances import check_instance_count
from acpl.compute import machine, run_parallel
from acpl.errors import InputError, MissingError
from acpl.evaluate import sign_test, wilson_interval
from acpl.outcome import FAILURE_CLASSES
from acpl.jsonio import write_json, write_text
from acpl.progress import progress_bar
from acpl.sim.scene import DEFAULT_ARM, check_arm
from acpl.sim.tasks import EVAL_SEED, SPLITS, START_MODES, TASKS, check_start_mode

#: The splits a variant's demonstrations may start from (``Variant.demos_split``).
DEMO_SPLITS = ("train", "spread-fixed", "spread-any")
#: A variant's keys that say where it is measured (not what it is): not part of its settings.
WHERE_KEYS = ("tasks", "seeds", "splits")
CONFIG_KEYS = ("tasks", "seeds", "episodes", "eval_seed", "demos", "variants", "splits", "jobs", "table1", "chains")
CHAIN_KEYS = ("compositions", "episodes", "runs")
CHAIN_RUN_KEYS = ("variant", "handover", "hold", "rest", "delay", "margin", "repose", "lift", "name", "swap",
                  "perception")
#: policy settings that change how a trained policy is run, not how it is trained
#: ``"round_afford": "task"`` (or ``"hold_frame"``, any key of ``acpl.policy.DECLARED_BY``) in a
#: variant's policy: each sub-task's own declaration (``afford_round``, ``afford_grasped``)
FROM_TASK = "task"
INFERENCE_SETTINGS = ("sampler", "inference_steps", "n_action_steps", "temporal_ensemble")


class StudyConfigError(InputError):
    """A study config that names an unknown setting or holds a bad value."""


def _check_folder_name(what: str, name: str) -> None:
    """Variants and chains runs name the folders their cells go to."""
    if not name or "/" in name or name.startswith("."):
        raise StudyConfigError(f"{what} {name!r} must be a non-empty folder name")


def _check_unique(what: str, names: list[str]) -> None:
    dup = sorted(n for n, c in Counter(names).items() if c > 1)
    if dup:
        raise StudyConfigError(f"{what} must be unique; repeated: {dup}")


@dataclass(frozen=True)
class Variant:
    """One row of a study: a frame, a start mode, the arm's gains, policy settings."""

    name: str
    frame: str = "oriented"
    start: str = "approach"
    policy: dict = field(default_factory=dict)
    description: str = ""
    #: only these sub-tasks / training seeds / evaluation splits (default: the study's)
    tasks: tuple[str, ...] | None = None
    seeds: tuple[int, ...] | None = None
    splits: tuple[str, ...] | None = None
    #: evaluate this other variant's checkpoints (only INFERENCE_SETTINGS may differ)
    checkpoints: str | None = None
    #: distil this flow variant's checkpoints into one-step students (acpl.distil); ``distil``
    #: holds :class:`acpl.distil.DistilConfig` settings
    teacher: str | None = None
    distil: dict | None = None
    #: the arm's joint gains (``acpl.sim.scene.ARM_GAINS``) for its demonstrations and evaluation
    arm: str = DEFAULT_ARM
    #: how its demonstrations' start yaws are chosen (``acpl.collect.SPREADS``)
    spread: str = "random"
    #: the split its demonstrations start from: ``train`` (the object rotated in place) or
    #: a Fig. 3 training set, ``spread-fixed`` or ``spread-any`` (``acpl.sim.tasks``)
    demos_split: str = "train"
    #: how many demonstrations it trains on (default: the study's ``demos``; Fig. 6b)
    demos: int | None = None
    #: a held object's grasp turned in the fingers over ``[low, high]`` degrees in its demonstrations
    #: (``acpl.collect.held_turns``; its evaluation starts keep the canonical grasp); None: canonical
    held_turn: list[float] | None = None
    #: and shifted towards the fingertips over ``[low, high]`` mm (``acpl.collect.held_depths``)
    held_depth: list[float] | None = None
    #: and tilted about the tool's x-axis over ``[low, high]`` degrees (``acpl.collect.held_tilts``)
    held_tilt: list[float] | None = None
    #: evaluate on this many held-out object instances (``acpl.evaluate.evaluate``; 0: the nominal tea set)
    instances: int = 0
    #: evaluate with the robot's base swaying at this peak speed (m/s; ``acpl.sim.base``; 0: a fixed base)
    base_speed: float = 0.0
    #: carry queued actions along with the base's motion (``acpl.runtime.drive``); only with ``base_speed``
    base_compensation: bool = True

    def demo_set(self, cfg: "StudyConfig") -> tuple:
        """What its demonstrations depend on: (start mode, arm, spread, demos split, how many,
        held turn, depth and tilt ranges or None)."""
        turn, depth, tilt = (None if r is None else tuple(float(x) for x in r)
                             for r in (self.held_turn, self.held_depth, self.held_tilt))
        return (self.start, self.arm, self.spread, self.demos_split, self.demos or cfg.demos, turn, depth, tilt)

    def data_dir(self, out: str, task: str, cfg: "StudyConfig") -> str:
        """Where its demonstrations of ``task`` are kept in the study folder ``out``."""
        start, arm, spread, split, n, turn, depth, tilt = self.demo_set(cfg)
        return data_path(out, start, arm, task, spread, split, None if n == cfg.demos else n, turn, depth, tilt)

    @property
    def trained_as(self) -> str:
        """The variant whose checkpoints this one evaluates (``checkpoints``) or distils
        (``teacher``); itself otherwise."""
        return self.checkpoints or self.teacher or self.name

    def validate(self) -> "Variant":
        from acpl.policy import PolicyConfig, PolicyConfigError

        _check_folder_name("variant name", self.name)
        try:
            F.check_frame(self.frame)
            check_start_mode(self.start)
            check_arm(self.arm)
            spread_quantiles(self.spread, 1, 0)
            if self.demos is not None and (isinstance(self.demos, bool) or not isinstance(self.demos, int)
                                           or self.demos < 1):
                raise StudyConfigError(f"demos must be a whole number >= 1, got {self.demos!r}")
            for key, unit, check in (("held_turn", "degrees", held_turns), ("held_depth", "mm", held_depths),
                                     ("held_tilt", "degrees", held_tilts)):
                r = getattr(self, key)
                if r is not None:
                    if not isinstance(r, (list, tuple)) or len(r) != 2:
                        raise StudyConfigError(f"{key} must be [low, high] in {unit}, got {r!r}")
                    check(tuple(r), 1, 0)
            if self.demos_split not in DEMO_SPLITS:
                raise StudyConfigError(f"unknown demos_split {self.demos_split!r}; choose one of {', '.join(DEMO_SPLITS)}")
            check_instance_count(self.instances)
            BaseSway(self.base_speed)
            if not isinstance(self.base_compensation, bool):
                raise StudyConfigError(f"base_compensation must be true or false, got {self.base_compensation!r}")
        except ValueError as e:
            raise StudyConfigError(f"variant {self.name!r}: {e}") from None
        try:  # the variant's frame and each cell's seed are the study's to choose
            PolicyConfig.check_names(self.policy, exclude=frozenset({"frame", "seed"}))
        except PolicyConfigError as e:
            raise StudyConfigError(f"variant {self.name!r}: {e}") from None
        unknown = [t for t in (self.tasks or ()) if t not in TASKS]
        if unknown:
            raise StudyConfigError(f"variant {self.name!r}: unknown tasks {unknown}; available: {', '.join(TASKS)}")
        unknown = [t for t in (self.splits or ()) if t not in SPLITS]
        if unknown:  # no splits at all (): a variant that only trains checkpoints another one evaluates
            raise StudyConfigError(f"variant {self.name!r}: unknown splits {unknown}; choose from {', '.join(SPLITS)}")
        if self.checkpoints is not None and self.teacher is not None:
            raise StudyConfigError(f"variant {self.name!r}: give checkpoints or teacher, not both")
        if (self.teacher is None) != (self.distil is None):
            raise StudyConfigError(f"variant {self.name!r}: teacher and distil go together")
        if self.distil is not None:
            from acpl.distil import DistilConfig

            try:
                DistilConfig(**self.distil)
            except (TypeError, ValueError) as e:
                raise StudyConfigError(f"variant {self.name!r}: bad distil settings {self.distil}: {e}") from None
        if self.checkpoints is not None or self.teacher is not None:
            training = sorted(set(self.policy) - set(INFERENCE_SETTINGS))
            if training:
                raise StudyConfigError(f"variant {self.name!r} evaluates {self.trained_as!r}'s checkpoints, so it may "
                                       f"only change {', '.join(INFERENCE_SETTINGS)}, not {training}")
        try:
            self.policy_config(0)
        except ValueError as e:
            raise StudyConfigError(f"variant {self.name!r}: {e}") from None
        return self

    def splits_in(self, cfg: "StudyConfig") -> list[str]:
        """The evaluation splits this variant is measured on: its own, within the study's."""
        return [s for s in cfg.splits if self.splits is None or s in self.splits]

    def cells(self, cfg: "StudyConfig") -> list[tuple[str, int]]:
        """(task, seed) pairs this variant is measured on: its own tasks and seeds, within the study's."""
        tasks = [t for t in cfg.tasks if self.tasks is None or t in self.tasks]
        seeds = [s for s in cfg.seeds if self.seeds is None or s in self.seeds]
        return [(t, s) for t in tasks for s in seeds]

    def policy_config(self, seed: int, task: str | None = None):
        """Its policy settings for training ``seed`` on ``task``: a declared setting given as
        ``"task"`` (``"round_afford": "task"``) takes the sub-task's own declaration (false
        where no task is named); no ``held_site``: none shown (not the library's ``"declared"``)."""
        from acpl.policy import DECLARED_BY, PolicyConfig

        kw = dict(self.policy)
        # a variant that names no held site shows none, as every variant did before PolicyConfig's default
        # became the recording's declaration (session 21; the tool site's, session 37), so each name keeps
        # the meaning its cells hold
        kw.setdefault("held_site", None)
        kw.setdefault("tool_site", None)  # and no tool site: the grasp point, as before it became declared (session 37)
        if "down_dims" in kw:
            kw["down_dims"] = tuple(kw["down_dims"])
        for key, attr in DECLARED_BY.items():
            if kw.get(key) == FROM_TASK:
                kw[key] = task is not None and bool(getattr(TASKS[task], attr))
        return PolicyConfig(frame=self.frame, seed=seed, **kw)


@dataclass(frozen=True)
class ChainRun:
    """One row group of the chains stage: a variant's sub-policies chained under one hand-over rule."""

    name: str
    variant: str
    handover: str = "progress"
    hold: int = PAPER_HOLD  # not the library's DEFAULT_HOLD: the module docstring says why
    #: sub-task -> the variant whose policy it chains instead of ``variant``'s (one sub-policy changed)
    swap: dict = field(default_factory=dict)
    #: where the affordance frames come from (``acpl.perception.sources.PERCEPTION``; ``acpl.chain.make_env``)
    perception: str = "truth"
    #: m: the hand-over also waits for the tool to come to rest (``acpl.chain.Handover.rest``); None: it does not
    rest: float | None = None
    #: executed actions the sub-policy runs on once the hand-over's condition is met (``acpl.chain.Handover.delay``)
    delay: int = 0
    #: progress: the hold's actions after its first need only pass the threshold less this (``Handover.margin``)
    margin: float = 0.0
    #: a sub-task after the first that starts with an empty gripper starts in the home's posture (``Handover.repose``)
    repose: bool = False
    #: every hand-over's approach from below its pre-pose first rises to the pre-pose's height (``Handover.lift``)
    lift: bool = False

    def variant_of(self, task: str) -> str:
        """The variant whose policy of ``task`` this run chains."""
        return self.swap.get(task, self.variant)

    @classmethod
    def from_json(cls, d: dict) -> "ChainRun":
        if not isinstance(d, dict) or "variant" not in d:
            raise StudyConfigError(f"a chains run must be an object naming its variant, got {d!r}")
        extra = sorted(set(d) - set(CHAIN_RUN_KEYS))
        if extra:
            raise StudyConfigError(f"chains run {d!r}: unknown keys {extra}; choose from {', '.join(CHAIN_RUN_KEYS)}")
        swap = d.get("swap") or {}
        if not isinstance(swap, dict) or not all(isinstance(k, str) and isinstance(x, str) for k, x in swap.items()):
            raise StudyConfigError(f"chains run {d!r}: swap must map sub-task names to variant names")
        from acpl.perception.sources import PERCEPTION

        perception = d.get("perception", cls.perception)
        if perception not in PERCEPTION:
            raise StudyConfigError(f"chains run {d!r}: unknown perception {perception!r}; choose from {', '.join(PERCEPTION)}")
        run = cls(name="", variant=d["variant"], handover=d.get("handover", "progress"), hold=d.get("hold", cls.hold),
                  swap=dict(swap), perception=perception, rest=d.get("rest"), delay=d.get("delay", 0),
                  margin=d.get("margin", 0.0), repose=d.get("repose", False), lift=d.get("lift", False))
        return replace(run, name=d.get("name") or run.default_name())

    def rule(self):
        from acpl.chain import Handover

        try:
            return Handover(self.handover, self.hold, self.rest, self.delay, self.margin, self.repose, self.lift)
        except ValueError as e:
            raise StudyConfigError(f"chains run {self.name!r}: {e}") from None

    def default_name(self) -> str:
        seen = "" if self.perception == "truth" else f"+{self.perception}"
        swapped = "".join(f"+{task}={v}" for task, v in sorted(self.swap.items()))
        if self.handover == "oracle":
            return (f"{self.variant}+oracle" + ("+repose" if self.repose else "") + ("+lift" if self.lift else "")
                    + f"{swapped}{seen}")
        rule = "" if self.handover == "progress" else f"+{self.handover}"
        rest = "" if self.rest is None else f"+rest{self.rest * 1000:g}mm"
        delay = f"+delay{self.delay}" if self.delay else ""
        margin = f"+margin{self.margin:g}" if self.margin else ""
        repose = ("+repose" if self.repose else "") + ("+lift" if self.lift else "")
        return (f"{self.variant}{rule}" + ("" if self.hold == PAPER_HOLD else f"+hold{self.hold}") + margin + rest + delay
                + repose + swapped + seen)


@dataclass(frozen=True)
class ChainStage:
    compositions: tuple[str, ...] = ()
    episodes: int = 25
    runs: tuple[ChainRun, ...] = ()

    @classmethod
    def from_json(cls, d: dict | None) -> "ChainStage":
        if not d:
            return cls()
        extra = sorted(set(d) - set(CHAIN_KEYS))
        if extra:
            raise StudyConfigError(f"chains: unknown keys {extra}; choose from {', '.join(CHAIN_KEYS)}")
        return cls(tuple(d.get("compositions", ())), int(d.get("episodes", 25)),
                   tuple(ChainRun.from_json(r) for r in d.get("runs", ())))

    def to_json(self) -> dict:
        return {"compositions": list(self.compositions), "episodes": self.episodes,
                "runs": [asdict(r) for r in self.runs]} if self.runs else {}

    def validate(self, variants: list[str]) -> "ChainStage":
        from acpl.chain import COMPOSITIONS

        unknown = [c for c in self.compositions if c not in COMPOSITIONS]
        if unknown:
            raise StudyConfigError(f"chains: unknown compositions {unknown}; available: {', '.join(COMPOSITIONS)}")
        if self.episodes < 1:
            raise StudyConfigError(f"chains: episodes must be at least 1, got {self.episodes}")
        _check_unique("chains: run names", [r.name for r in self.runs])
        for r in self.runs:
            for v in (r.variant, *r.swap.values()):
                if v not in variants:
                    raise StudyConfigError(f"chains run {r.name!r} names no variant of the config: {v!r}")
            if any(t not in TASKS for t in r.swap):
                raise StudyConfigError(f"chains run {r.name!r} swaps unknown sub-tasks "
                                       f"{sorted(t for t in r.swap if t not in TASKS)}; available: {', '.join(TASKS)}")
            _check_folder_name("chains run name", r.name)
            r.rule()
        return self


@dataclass
class StudyConfig:
    variants: list[Variant]
    tasks: tuple[str, ...] = ("place-cup-on-saucer", "rotate-grasp-cup")
    seeds: tuple[int, ...] = (0, 1, 2)
    episodes: int = 20
    eval_seed: int = EVAL_SEED
    demos: int = 10
    splits: tuple[str, ...] = ("ind", "ood")
    jobs: int = 2
    #: Table 1's columns: a frame (or ``paper``) -> the variant measured for it, or a list of
    #: variants (each sub-task's row takes the first with cells for it, and names it: a default
    #: whose settings two variants measured on different sub-tasks); the report writes
    #: ``table1.md``, every sub-task x column with the paper's numbers beside
    table1: dict[str, str | list[str]] = field(default_factory=dict)
    #: the chains stage (:class:`ChainStage`): compositions chained from the variants' checkpoints
    chains: ChainStage = field(default_factory=ChainStage)

    def validate(self) -> "StudyConfig":
        if not self.variants:
            raise StudyConfigError("a study needs at least one variant")
        names = [v.validate().name for v in self.variants]
        _check_unique("variant names", names)
        by_name = {v.name: v for v in self.variants}
        for v in self.variants:
            if v.checkpoints is None and v.teacher is None:
                continue
            other = v.checkpoints or v.teacher
            src = by_name.get(other)
            trains = [n for n in names if not (by_name[n].checkpoints or by_name[n].teacher)]
            if src is None or src.name not in trains:
                raise StudyConfigError(f"variant {v.name!r}: {'checkpoints' if v.checkpoints else 'teacher'} {other!r} "
                                       f"must name a variant of the config that trains its own ({', '.join(trains)})")
            if v.teacher is not None and src.policy_config(0).objective != "flow":
                raise StudyConfigError(f"variant {v.name!r}: its teacher {src.name!r} must be a flow policy "
                                       f"(\"sampler\": \"flow\"), not {src.policy_config(0).sampler!r}")
            if (v.frame, *v.demo_set(self)) != (src.frame, *src.demo_set(self)):
                raise StudyConfigError(f"variant {v.name!r} evaluates {src.name!r}'s checkpoints, so it needs its frame "
                                       f"{src.frame!r}, start {src.start!r}, arm {src.arm!r}, spread {src.spread!r}, "
                                       f"demos split {src.demos_split!r} and {src.demos or self.demos} demonstrations, not "
                                       f"{v.frame!r}, {v.start!r}, {v.arm!r}, {v.spread!r}, {v.demos_split!r} and "
                                       f"{v.demos or self.demos}")
            bad = [k for k in v.policy if k not in INFERENCE_SETTINGS]
            if bad:  # (validated per variant too)
                raise StudyConfigError(f"variant {v.name!r} may not change {bad}")
        unknown = [t for t in self.tasks if t not in TASKS]
        if unknown or not self.tasks:
            raise StudyConfigError(f"unknown or no tasks {unknown}; available: {', '.join(TASKS)}")
        bad = [s for s in self.splits if s not in SPLITS]
        if bad:
            raise StudyConfigError(f"unknown splits {bad}; choose from {', '.join(SPLITS)}")
        for key in ("episodes", "demos", "jobs"):
            if int(getattr(self, key)) < 1:
                raise StudyConfigError(f"{key} must be at least 1, got {getattr(self, key)}")
        if not self.seeds:
            raise StudyConfigError("a study needs at least one training seed")
        from acpl.reproduce import PAPER_TABLE1

        columns = next(iter(PAPER_TABLE1.values()))
        for col, column in self.table1.items():
            if col not in columns:
                raise StudyConfigError(f"table1 column {col!r} is not one of the paper's: {', '.join(columns)}")
            if not table1_variants(column):
                raise StudyConfigError(f"table1 column {col!r} names no variant")
            for name in table1_variants(column):
                if name not in by_name:
                    raise StudyConfigError(f"table1 column {col!r} names no variant of the config: {name!r}")
        self.chains.validate(names)
        return self

    def chained(self) -> list[str]:
        """The chains stage's compositions whose sub-tasks are all in the study."""
        from acpl.chain import get_composition

        return [c for c in self.chains.compositions if all(t in self.tasks for t in get_composition(c))]

    def to_json(self) -> dict:
        d = asdict(self)
        d["variants"] = [_variant_json(v) for v in self.variants]
        d["chains"] = self.chains.to_json()
        return d

    @classmethod
    def from_json(cls, d: dict) -> "StudyConfig":
        unknown = sorted(set(d) - set(CONFIG_KEYS))
        if unknown:
            raise StudyConfigError(f"unknown study settings {unknown}; choose from {', '.join(CONFIG_KEYS)}")
        d = dict(d)
        vkeys = {f.name for f in fields(Variant)}
        variants = []
        for v in d.pop("variants", []):
            extra = sorted(set(v) - vkeys)
            if extra:
                raise StudyConfigError(f"variant {v.get('name')!r}: unknown keys {extra}; choose from {', '.join(sorted(vkeys))}")
            v = dict(v)
            for key in WHERE_KEYS:
                if v.get(key) is not None:
                    v[key] = tuple(v[key])
            variants.append(Variant(**v))
        for key in WHERE_KEYS:
            if key in d:
                d[key] = tuple(d[key])
        d["chains"] = ChainStage.from_json(d.get("chains"))
        return cls(variants=variants, **d).validate()


def load_config(path: str) -> StudyConfig:
    if not os.path.isfile(path):
        raise MissingError(f"no study config at {path!r}")
    with open(path) as f:
        try:
            d = json.load(f)
        except json.JSONDecodeError as e:
            raise StudyConfigError(f"{path} is not valid JSON: {e}") from None
    return StudyConfig.from_json(d)


def _variant_json(v: Variant) -> dict:
    """A variant as its JSON (what names its cells: tuples as lists)."""
    d = asdict(v)
    for key in WHERE_KEYS:
        if d[key] is not None:
            d[key] = list(d[key])
    return d


def cell_path(out: str, variant: str, task: str, seed: int, split: str) -> str:
    return os.path.join(out, "cells", variant, task, f"s{seed}-{split}.json")


def _check_same_variants(out: str, cfg: StudyConfig) -> None:
    """A variant's name stands for its settings: refuse a study folder whose cells were
    made under the same name with other settings."""
    path = os.path.join(out, "config.json")
    if os.path.isfile(path):
        with open(path) as f:
            before = json.load(f)
        old = {v["name"]: v for v in before.get("variants", [])}
        for v in cfg.variants:
            new = _record(v, cfg)
            if v.name in old and "resolved" not in old[v.name]:
                new.pop("resolved")  # recorded before resolved settings were: compare what both have
            elif v.name in old:
                from acpl.policy import DECLARED_BY, LEGACY_SETTINGS

                for key in DECLARED_BY:  # a declared setting recorded before it existed: the folder's recordings
                    if key not in old[v.name]["resolved"] and new["resolved"].get(key) is None:  # are as old and
                        new["resolved"][key] = LEGACY_SETTINGS[key]  # declare none, so None trains as those cells did
            if v.name in old and _settings(old[v.name]) != _settings(new):
                raise StudyConfigError(f"variant {v.name!r} in {out} was measured with other settings "
                                       f"({old[v.name]}); give the new settings a new name")
        for k in ("eval_seed", "demos"):
            prev = before.get(k)
            if prev is not None and prev != getattr(cfg, k):
                raise StudyConfigError(f"{out} was made with {k}={prev}, not {getattr(cfg, k)}; use a new --out")
        merged = {**old, **{v.name: _record(v, cfg) for v in cfg.variants}}
    else:
        merged = {v.name: _record(v, cfg) for v in cfg.variants}
    write_json(path, {**cfg.to_json(), "variants": list(merged.values())})


def _record(v: Variant, cfg: StudyConfig) -> dict:
    """A variant as the study folder records it: its JSON and every policy setting it
    resolves to, so that a later change of acpl's defaults cannot pass unnoticed (a
    variant evaluating another's checkpoints resolves to that one's settings with its
    own inference settings)."""
    src = next((s for s in cfg.variants if s.name == v.trained_as), None) if v.trained_as != v.name else None
    resolved = (v if src is None else replace(src, policy={**src.policy, **v.policy})).policy_config(0).to_json()
    resolved.pop("seed")
    return {**_variant_json(v), "resolved": resolved}


def _settings(v: dict) -> dict:
    """What a variant's cells depend on (not its description, nor where it is measured);
    the resolved policy settings where both records have them."""
    from acpl.policy import LEGACY_SETTINGS

    from acpl.policy import LEGACY_ARM

    d = {k: v.get(k) for k in ("frame", "start", "checkpoints", "teacher", "distil")}
    d["arm"] = v.get("arm") or LEGACY_ARM  # records from before the arm was a setting
    d["spread"] = v.get("spread") or "random"  # and before the spread was
    d["demos_split"] = v.get("demos_split") or "train"  # and before the Fig. 3 training sets
    d["demos"] = v.get("demos")  # and before a variant had its own number of demonstrations
    for key in ("held_turn", "held_depth", "held_tilt"):  # and before held grasps varied
        d[key] = None if v.get(key) is None else [float(x) for x in v[key]]
    d["instances"] = v.get("instances") or 0  # and before instances were
    d["base_speed"] = v.get("base_speed") or 0.0  # and before the base moved
    d["base_compensation"] = v.get("base_compensation", True)
    d["policy"] = {**LEGACY_SETTINGS, **(v.get("policy") or {})}
    if "resolved" in v and not (v.get("checkpoints") or v.get("teacher")):  # those train nothing of their own:
        d["resolved"] = {**LEGACY_SETTINGS, **v["resolved"]}  # their source is compared as its own variant
    return d


def _cell_job(job: tuple) -> dict:
    """Train one (variant, task, seed) policy if needed, then evaluate its missing splits.
    Runs in a worker process; writes each cell's JSON as soon as it is done."""
    from acpl.compute import use_threads
    from acpl.evaluate import evaluate
    from acpl.policy import load, train

    use_threads(1)  # jobs run side by side, one per core
    out, variant_d, source_d, task, seed, data, splits, episodes, eval_seed = job
    v, src = (Variant(**{k: x for k, x in d.items() if k not in WHERE_KEYS}) for d in (variant_d, source_d))
    ck = os.path.join(out, "checkpoints", src.name, task, f"s{seed}")
    t = time.perf_counter()
    train_s = None
    if not is_trained(ck):
        train(data, src.policy_config(seed, task), ck, progress=False, threads=1)
        train_s = time.perf_counter() - t
    if v.teacher is not None:  # src is the teacher; the student is this variant's own checkpoint
        from acpl.distil import DistilConfig, distil

        teacher_ck, ck = ck, os.path.join(out, "checkpoints", v.name, task, f"s{seed}")
        if not is_trained(ck):
            t = time.perf_counter()
            distil(teacher_ck, data, ck, DistilConfig(**{"seed": seed, **v.distil}), progress=False, threads=1)
            train_s = time.perf_counter() - t
    policy = _sampled_as(load(ck), v)
    train_loss = final_train_loss(ck)
    done = {}
    for split in splits:
        path = cell_path(out, v.name, task, seed, split)
        if os.path.isfile(path):
            continue
        t = time.perf_counter()
        res = evaluate(policy, task, split, episodes, eval_seed, progress=False, instances=v.instances,
                       base_speed=v.base_speed, base_compensation=v.base_compensation)
        res.update({"variant": v.name, "train_seed": seed, "eval_seconds": time.perf_counter() - t,
                    "train_seconds": train_s, "train_loss": train_loss, "checkpoint": ck, "sampler": policy.cfg.sampler,
                    "inference_steps": policy.cfg.inference_steps, "n_action_steps": policy.cfg.n_action_steps,
                    "temporal_ensemble": policy.cfg.temporal_ensemble, "machine": machine()})
        write_json(path, res)
        done[split] = res["success_rate"]
    return {"variant": v.name, "task": task, "seed": seed, "done": done}


def _sampled_as(policy, v: Variant):
    """``policy`` with ``v``'s inference settings: a variant evaluating another's checkpoints samples its own way."""
    for key in INFERENCE_SETTINGS:
        if key in v.policy:
            setattr(policy.cfg, key, v.policy[key])
    policy.cfg.validate()
    policy.check_sampler(policy.cfg.sampler)
    return policy


def is_trained(checkpoint: str) -> bool:
    """Whether ``checkpoint`` holds a finished training: ``history.json`` is written at its end, where
    ``config.json`` is also in every snapshot an interrupted training leaves to resume from."""
    return os.path.isfile(os.path.join(checkpoint, "history.json"))


def checkpoint_dir(out: str, v: Variant, task: str, seed: int) -> str:
    """The checkpoint ``v`` is evaluated with: a distilled student's own, else that of the variant it was trained as."""
    return os.path.join(out, "checkpoints", v.name if v.teacher is not None else v.trained_as, task, f"s{seed}")


def chain_cell_path(out: str, run: str, composition: str, seed: int, split: str) -> str:
    return os.path.join(out, "chains", run, composition, f"s{seed}-{split}.json")


def _chain_job(job: tuple) -> dict:
    """Chain one run's sub-policies on one composition, training seed and split (a worker process)."""
    from acpl.chain import Handover, evaluate_chain, get_composition
    from acpl.compute import use_threads
    from acpl.policy import load

    use_threads(1)
    out, run_d, variant_d, composition, seed, split, episodes, eval_seed, chained_d = job
    run = ChainRun(**run_d)
    v = Variant(**{k: x for k, x in variant_d.items() if k not in WHERE_KEYS})
    chained = [Variant(**{k: x for k, x in d.items() if k not in WHERE_KEYS}) for d in chained_d]
    cks = [checkpoint_dir(out, c, t, seed) for c, t in zip(chained, get_composition(composition))]
    policies = [_sampled_as(load(ck), c) for ck, c in zip(cks, chained)]
    t = time.perf_counter()
    res = evaluate_chain(composition, policies, split, episodes, eval_seed, progress=False,
                         handover=run.rule(), perception=run.perception)
    res.update({"run": run.name, "variant": v.name, "train_seed": seed, "eval_seconds": time.perf_counter() - t,
                "checkpoints": cks, "thresholds": [float(p.progress_threshold) for p in policies], "machine": machine()})
    write_json(chain_cell_path(out, run.name, composition, seed, split), res)
    return {"run": run.name, "composition": composition, "seed": seed, "split": split, "success": res["success_rate"]}


def _fit_done_detectors(cfg: StudyConfig, out: str, jobs: list[tuple]) -> None:
    """Fit the done detector (:mod:`acpl.done`) of every checkpoint a ``done`` hand-over will
    chain that has none (trained before detectors existed), on its own demonstrations, here
    and once, before the chain jobs run side by side."""
    from acpl.chain import get_composition
    from acpl.done import SETTINGS
    from acpl.policy import fit_done

    by_name = {v.name: v for v in cfg.variants}
    for _, run_d, _, comp, seed, *_ in jobs:
        if run_d["handover"] != "done":
            continue
        run = ChainRun(**run_d)
        for task in get_composition(comp):
            v = by_name[run.variant_of(task)]
            ck = checkpoint_dir(out, v, task, seed)
            if not os.path.isfile(os.path.join(ck, SETTINGS)):
                fit_done(ck, v.data_dir(out, task, cfg))


def _chain_jobs(cfg: StudyConfig, out: str) -> tuple[list[tuple], list[str]]:
    """The chains stage's missing cells as jobs, and what cannot run yet (a checkpoint missing)."""
    from acpl.chain import get_composition

    by_name = {v.name: v for v in cfg.variants}
    jobs, blocked = [], []
    for run in cfg.chains.runs:
        v = by_name[run.variant]
        seeds = [s for s in cfg.seeds if v.seeds is None or s in v.seeds]
        for comp in cfg.chained():
            chained = [by_name[run.variant_of(t)] for t in get_composition(comp)]
            for seed in seeds:
                missing = [t for c, t in zip(chained, get_composition(comp)) if not is_trained(checkpoint_dir(out, c, t, seed))]
                if missing:
                    blocked.append(f"{run.name} {comp} s{seed}: no checkpoint for {', '.join(missing)}")
                    continue
                for split in cfg.splits:
                    if not os.path.isfile(chain_cell_path(out, run.name, comp, seed, split)):
                        jobs.append((out, asdict(run), _variant_json(v), comp, seed, split, cfg.chains.episodes,
                                     cfg.eval_seed, [_variant_json(c) for c in chained]))
    return jobs, blocked


def final_train_loss(checkpoint: str | None) -> float | None:
    """The smoothed training loss a checkpoint ended with (``history.json``), None if it has
    none. Runs that stayed on the loss plateau near 0.1 end an order of magnitude above
    converged ones (docs/generalisation), so a study reports it beside each seed's success."""
    if not checkpoint:
        return None
    path = os.path.join(checkpoint, "history.json")
    if not os.path.isfile(path):
        return None
    with open(path) as f:
        hist = json.load(f)
    if "final_loss" in hist:
        return float(hist["final_loss"])
    losses = hist.get("train_loss") or []
    return float(np.mean(losses[-5:])) if losses else None


def run_study(cfg: StudyConfig, out: str, progress: bool = True, ray: str | None = None) -> dict:
    """Collect, train and evaluate every missing cell of ``cfg`` into ``out``; then
    summarise every cell of the config's variants (``study.json``, ``.md``, ``.png``).
    Variants that evaluate another's checkpoints run after every training variant, so
    no checkpoint is trained by two processes at once. ``ray``: run the cells as Ray
    tasks (``compute.run_parallel``)."""
    from acpl.collect import collect

    cfg.validate()
    _check_same_variants(out, cfg)
    by_name = {v.name: v for v in cfg.variants}
    needed = {(v.demo_set(cfg), t): v for v in cfg.variants for t, _ in v.cells(cfg)}  # one variant per set
    for (demo_set, task), v in sorted(needed.items(), key=lambda kv: repr(kv[0])):
        start, arm, spread, split, n, turn, depth, tilt = demo_set
        data = v.data_dir(out, task, cfg)
        if not os.path.isfile(os.path.join(data, "summary.json")):
            collect(task, n, split, 0, data, progress=progress, start=start, arm=arm, spread=spread, held_turn=turn,
                    held_depth=depth, held_tilt=tilt)
    cells = [(seed, i, task, v) for i, v in enumerate(cfg.variants) for task, seed in v.cells(cfg)]
    phases: tuple[list, list] = ([], [])  # (variants that train, variants that reuse their checkpoints)
    for seed, _, task, v in sorted(cells, key=lambda c: (c[0], c[1])):  # seed-major: every first seed first
        missing = [s for s in v.splits_in(cfg) if not os.path.isfile(cell_path(out, v.name, task, seed, s))]
        # a variant measured on no split (splits ()) only trains, for the chains or a variant reusing its checkpoints
        train_only = v.splits == () and v.trained_as == v.name and not is_trained(checkpoint_dir(out, v, task, seed))
        if missing or train_only:
            src = by_name[v.trained_as]
            phases[v.checkpoints is not None or v.teacher is not None].append(
                (out, _variant_json(v), _variant_json(src), task, seed, v.data_dir(out, task, cfg),
                 tuple(missing), cfg.episodes, cfg.eval_seed))
    for jobs in phases:
        _run_jobs(_cell_job, jobs, cfg.jobs, progress, ray, "study",
                  lambda r: f"{r['variant']} {r['task']} s{r['seed']}: "
                            + ", ".join(f"{k} {x:.0%}" for k, x in r["done"].items()))
    chain_jobs, blocked = _chain_jobs(cfg, out)
    for line in blocked:
        print(f"chains: not run, {line}")
    _fit_done_detectors(cfg, out, chain_jobs)
    _run_jobs(_chain_job, chain_jobs, cfg.jobs, progress, ray, "chains",
              lambda r: f"{r['run']} {r['composition']} s{r['seed']} {r['split']}: {r['success']:.0%}")
    return report_study(cfg, out)


def _run_jobs(fn, jobs: list[tuple], n_jobs: int, progress: bool, ray: str | None, desc: str, line) -> None:
    """Run ``fn`` over ``jobs``, ``n_jobs`` side by side (see ``compute.run_parallel``), writing
    ``line(result)`` above the progress bar as each finishes."""
    if not jobs:
        return
    where = "on Ray" if ray is not None else f"{n_jobs} at a time"
    bar = progress_bar(run_parallel(fn, jobs, n_jobs, ray), total=len(jobs), desc=f"{desc} ({where})",
                       enabled=progress)
    for r in bar:
        bar.write(line(r))


def data_path(out: str, start: str, arm: str, task: str, spread: str = "random", split: str = "train",
              count: int | None = None, held_turn: tuple[float, float] | None = None,
              held_depth: tuple[float, float] | None = None, held_tilt: tuple[float, float] | None = None) -> str:
    """Where a study keeps the demonstrations of ``task`` for a start mode, an arm, a
    spread of start yaws, the split they start from, when it is not the study's their
    number, and a held object's turn, depth and tilt ranges (every frame of the study trains on the same ones)."""
    name = start if arm == DEFAULT_ARM else f"{start}-{arm}"
    name = name if spread == "random" else f"{name}-{spread}"
    name = name if split == "train" else f"{name}-{split}"
    name = name if held_turn is None else f"{name}-turn{held_turn[0]:g}..{held_turn[1]:g}"
    name = name if held_depth is None else f"{name}-depth{held_depth[0]:g}..{held_depth[1]:g}"
    name = name if held_tilt is None else f"{name}-tilt{held_tilt[0]:g}..{held_tilt[1]:g}"
    return os.path.join(out, "data", name if count is None else f"{name}-n{count}", task)


def report_study(cfg: StudyConfig, out: str) -> dict:
    """Pool the cells of ``cfg`` that exist in ``out`` into ``study.json``, ``study.md`` and ``study.png``."""
    summary = summarise(cfg, out)
    write_json(os.path.join(out, "study.json"), summary)
    write_text(os.path.join(out, "study.md"), study_markdown(summary) + "\n")
    plot_study(summary, os.path.join(out, "study.png"))
    if cfg.table1:
        write_text(os.path.join(out, "table1.md"), table1_markdown(summary) + "\n")
    if summary["chains"]:
        write_text(os.path.join(out, "chains.md"), chains_markdown(summary) + "\n")
    if _transfer_rows(summary):
        write_text(os.path.join(out, "transfer.md"), transfer_markdown(summary) + "\n")
        plot_base_speed(summary, os.path.join(out, "moving-base.png"))
    if _fig3_rows(summary):
        write_text(os.path.join(out, "fig3.md"), fig3_markdown(summary) + "\n")
        plot_fig3(summary, os.path.join(out, "fig3.png"))
    if _fig6b_rows(summary):
        write_text(os.path.join(out, "fig6b.md"), fig6b_markdown(summary) + "\n")
        plot_fig6b(summary, os.path.join(out, "fig6b.png"))
    return summary


def _read_cells(paths) -> list[dict]:
    """The cells among ``paths`` that exist (seeds not measured yet have none)."""
    cells = []
    for path in paths:
        if os.path.isfile(path):
            with open(path) as f:
                cells.append(json.load(f))
    return cells


def summarise(cfg: StudyConfig, out: str) -> dict:
    """Pool each (variant, task, split) over the training seeds whose cells exist."""
    rows = []
    for v in cfg.variants:
        for task in dict.fromkeys(t for t, _ in v.cells(cfg)):
            for split in v.splits_in(cfg):
                cells = _read_cells(cell_path(out, v.name, task, seed, split)
                                    for seed in dict.fromkeys(s for t, s in v.cells(cfg) if t == task))
                if not cells:
                    continue
                k = sum(int(e["success"]) for c in cells for e in c["per_episode"])
                n = sum(c["episodes"] for c in cells)
                lo, hi = wilson_interval(k, n)
                fails, reasons = Counter(), Counter()
                for c in cells:
                    fails.update(c["failures"])
                    reasons.update(c.get("reasons", {}))  # cells before acpl.outcome have none
                rows.append({
                    "variant": v.name, "frame": v.frame, "start": v.start, "arm": v.arm, "policy": v.policy, "task": task,
                    "split": split, "successes": k, "episodes": n, "success_rate": k / n, "ci_low": lo, "ci_high": hi,
                    "per_seed": {str(c["train_seed"]): c["success_rate"] for c in cells},
                    "train_loss_per_seed": {str(c["train_seed"]): c["train_loss"] if "train_loss" in c
                                            else final_train_loss(c.get("checkpoint")) for c in cells},
                    "failures": {c: int(fails.get(c, 0)) for c in FAILURE_CLASSES},
                    "reasons": dict(reasons),
                    "seconds_per_episode": (sum(c["eval_seconds"] for c in cells) / n
                                            if all("eval_seconds" in c for c in cells) else None),
                })
                if v.instances:
                    rows[-1]["instances"] = _pool_instances(cells)
    return {"config": cfg.to_json(), "rows": rows, "chains": summarise_chains(cfg, out)}


def _pool_instances(cells: list[dict]) -> dict[str, dict]:
    """Per object instance: successes and episodes over the cells (``acpl.evaluate.summarise_instances``)."""
    pooled: dict[str, dict] = {}
    for c in cells:
        for k, r in c.get("instances", {}).items():
            p = pooled.setdefault(k, {"successes": 0, "episodes": 0, "objects": r["objects"]})
            p["successes"] += r["successes"]
            p["episodes"] += r["episodes"]
    return dict(sorted(pooled.items(), key=lambda kv: int(kv[0])))


def paired(cfg: StudyConfig, out: str, a: str, b: str) -> list[dict]:
    """Variants ``a`` and ``b`` of ``cfg`` episode by episode, from the cells in ``out``.

    Per sub-task and split both are measured on, over the training seeds both have a cell
    for, an episode of ``a`` is paired with ``b``'s of the same training seed and evaluation
    start. A row counts the pairs where both, only ``a``, only ``b`` or neither succeeded,
    and the exact sign test's p on the discordant ones (``acpl.evaluate.sign_test``): with
    the same starts for both, this separates variants that pooled intervals cannot.
    """
    names = [v.name for v in cfg.variants]
    for name in (a, b):
        if name not in names:
            raise StudyConfigError(f"--paired: no variant {name!r} in the study; choose from {', '.join(names)}")
    if a == b:
        raise StudyConfigError(f"--paired needs two different variants, got {a!r} twice")
    va, vb = (cfg.variants[names.index(n)] for n in (a, b))
    rows, cells_a, cells_b = [], va.cells(cfg), set(vb.cells(cfg))
    for task in dict.fromkeys(t for t, _ in cells_a):
        seeds = [s for t, s in cells_a if t == task and (t, s) in cells_b]
        for split in (s for s in va.splits_in(cfg) if s in vb.splits_in(cfg)):
            counts = Counter()
            used = []
            for seed in seeds:
                cells = _read_cells([cell_path(out, a, task, seed, split), cell_path(out, b, task, seed, split)])
                if len(cells) < 2:
                    continue
                by_start = [{e["seed"]: bool(e["success"]) for e in c["per_episode"]} for c in cells]
                starts = sorted(set(by_start[0]) & set(by_start[1]))
                if not starts:
                    continue
                used.append(seed)
                for start in starts:
                    counts[(by_start[0][start], by_start[1][start])] += 1
            if not used:
                continue
            n = sum(counts.values())
            only_a, only_b = counts[(True, False)], counts[(False, True)]
            rows.append({"task": task, "split": split, "seeds": used, "pairs": n,
                         "both": counts[(True, True)], "only_a": only_a, "only_b": only_b,
                         "neither": counts[(False, False)],
                         "a_rate": (counts[(True, True)] + only_a) / n, "b_rate": (counts[(True, True)] + only_b) / n,
                         "p": sign_test(only_a, only_b)})
    return rows


def paired_markdown(rows: list[dict], a: str, b: str) -> str:
    """``paired``'s rows as a Markdown table."""
    lines = [f"`{a}` against `{b}`, episode by episode (the same training seed and evaluation start)", "",
             f"| sub-task | split | training seeds | pairs | `{a}` | `{b}` | both | only `{a}` | only `{b}` | neither "
             "| sign test p |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {r['split'].upper()} | {', '.join(map(str, r['seeds']))} | {r['pairs']} | "
                     f"{_pct(r['a_rate'])} | {_pct(r['b_rate'])} | {r['both']} | {r['only_a']} | {r['only_b']} | "
                     f"{r['neither']} | {r['p']:.2g} |")
    if not rows:
        lines.append("| (no cells of both on the same training seed) | | | | | | | | | | |")
    return "\n".join(lines)


def report_paired(cfg: StudyConfig, out: str, a: str, b: str) -> list[dict]:
    """Write ``paired``'s rows to ``paired-A-vs-B.json`` and ``.md`` in ``out``."""
    rows = paired(cfg, out, a, b)
    stem = os.path.join(out, f"paired-{a}-vs-{b}")
    write_json(stem + ".json", {"a": a, "b": b, "rows": rows})
    write_text(stem + ".md", paired_markdown(rows, a, b) + "\n")
    return rows


def summarise_chains(cfg: StudyConfig, out: str) -> list[dict]:
    """Pool each chains-stage (run, composition, split) over the training seeds whose cells exist."""
    from acpl.chain import get_composition

    rows = []
    for run in cfg.chains.runs:
        for comp in cfg.chained():
            for split in cfg.splits:
                cells = _read_cells(chain_cell_path(out, run.name, comp, seed, split) for seed in cfg.seeds)
                if not cells:
                    continue
                eps = [e for c in cells for e in c["per_episode"]]
                k, n = sum(int(e["success"]) for e in eps), len(eps)
                lo, hi = wilson_interval(k, n)
                tasks = get_composition(comp)
                rows.append({
                    "run": run.name, "variant": run.variant, "handover": run.rule().describe(), "composition": comp,
                    "perception": run.perception,
                    "split": split, "successes": k, "episodes": n, "success_rate": k / n, "ci_low": lo, "ci_high": hi,
                    "per_seed": {str(c["train_seed"]): c["success_rate"] for c in cells},
                    "reached": {t: sum(t in e["reached"] for e in eps) for t in tasks},
                    "done": {t: sum(t in e["done"] for e in eps) for t in tasks},
                    "reasons": dict(Counter(e["reason"] for e in eps if not e["success"]).most_common()),
                })
    return rows


def chains_markdown(summary: dict) -> str:
    """One row per chains run, composition and split: success pooled over the training
    seeds (Wilson interval, per seed), how many chains reached / finished each sub-task,
    and why the others failed (``REASON@SUB-TASK``)."""
    lines = ["| run | hand-over | composition | split | success (95% CI) | per seed | reached / done per sub-task | "
             "failures |", "|---|---|---|---|---|---|---|---|"]
    for r in summary["chains"]:
        reach = ", ".join(f"{t}: {r['reached'][t]}/{r['done'][t]}" for t in r["reached"])
        fails = ", ".join(f"{k} {n}" for k, n in r["reasons"].items()) or "—"
        lines.append(f"| {r['run']} | {r['handover']} | {r['composition']} | {r['split'].upper()} | "
                     f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}] ({r['successes']}/{r['episodes']}) | "
                     f"{' / '.join(_pct(x) for x in r['per_seed'].values())} | {reach} | {fails} |")
    return "\n".join(lines)


def _condition(v: dict) -> str:
    """What a variant changes in its evaluation, in words ("" for the nominal setting)."""
    parts = [f"{v['instances']} held-out instances"] if v.get("instances") else []
    if v.get("base_speed"):
        parts.append(f"base at {100 * v['base_speed']:g} cm/s"
                     + ("" if v.get("base_compensation", True) else ", not compensated"))
    return ", ".join(parts)


def _transfer_rows(summary: dict) -> list[tuple[dict, dict, dict | None]]:
    """(variant, row, the same policies' nominal row on the row's seeds) for every row of a
    variant evaluated off its training conditions: on held-out instances or a moving base."""
    variants = {v["name"]: v for v in summary["config"]["variants"]}
    nominal = {(r["variant"], r["task"], r["split"]): r for r in summary["rows"]}
    out = []
    for r in summary["rows"]:
        v = variants[r["variant"]]
        if v.get("instances") or v.get("base_speed"):
            ref = nominal.get((v.get("checkpoints"), r["task"], r["split"]))
            out.append((v, r, _on_seeds(ref, r["per_seed"])))
    return out


def transfer_markdown(summary: dict) -> str:
    """Figs. 9 and 10: for each variant evaluated on held-out object instances or with a
    moving base, per sub-task and split, its success beside the same checkpoints' in the
    nominal setting (same training seeds and starts), the fraction of it kept, and for
    instances each instance's successes pooled over the seeds."""
    cell = lambda x: f"{_pct(x['success_rate'])} [{_pct(x['ci_low'])}, {_pct(x['ci_high'])}] ({x['successes']}/{x['episodes']})"
    lines = ["| variant | frame | sub-task | split | condition | success (95% CI) | same policies, nominal (95% CI) | "
             "kept | per instance |", "|---|---|---|---|---|---|---|---|---|"]
    for v, r, ref in _transfer_rows(summary):
        condition = _condition(v)
        kept = f"{_pct(r['success_rate'] / ref['success_rate'])}" if ref and ref["success_rate"] > 0 else "—"
        per = ", ".join(f"{k}: {x['successes']}/{x['episodes']}" for k, x in r.get("instances", {}).items()) or "—"
        lines.append(f"| {r['variant']} | {r['frame']} | {r['task']} | {r['split'].upper()} | {condition} | {cell(r)} | "
                     f"{cell(ref) if ref else '—'} | {kept} | {per} |")
    return "\n".join(lines)


def plot_base_speed(summary: dict, path: str) -> bool:
    """Fig. 10: success against the base's speed, one panel per sub-task, a line per set
    of policies and split (0 cm/s: the same policies on the fixed base), Wilson intervals
    as bars. Returns False (and draws nothing) when no variant moved the base."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curves: dict[tuple[str, str], dict[tuple[str, str], list]] = {}
    for v, r, ref in _transfer_rows(summary):
        if v.get("instances") or not v.get("base_speed"):
            continue
        comp = "" if v.get("base_compensation", True) else ", not compensated"
        source = v.get("checkpoints") or v["name"]  # one line per set of policies
        line = curves.setdefault(r["task"], {}).setdefault((f"{r['frame']} ({source})", r["split"] + comp), [])
        line.append((100 * v["base_speed"], r))
        if ref is not None and not any(x == 0 for x, _ in line):
            line.append((0.0, ref))
    if not curves:
        return False
    fig, axes = plt.subplots(1, len(curves), figsize=(0.6 + 3.2 * len(curves), 3.4), squeeze=False)
    for ax, (task, lines) in zip(axes[0], curves.items()):
        for (frame, split), pts in sorted(lines.items()):
            pts.sort(key=lambda p: p[0])
            x = [p[0] for p in pts]
            y = [p[1]["success_rate"] for p in pts]
            err = [[p[1]["success_rate"] - p[1]["ci_low"] for p in pts], [p[1]["ci_high"] - p[1]["success_rate"] for p in pts]]
            ax.errorbar(x, y, err, marker="o", capsize=2, lw=1, ls="-" if split.startswith("ood") else "--",
                        label=f"{frame} {split.upper()}")
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("base speed (cm/s)")
        ax.set_ylim(0, 1.05)
        ax.legend(fontsize=6, loc="lower left")
    axes[0][0].set_ylabel("success (95% CI)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


#: Fig. 3's training sets in the table's order (``Variant.demos_split``), with their headings.
FIG3_SETS: dict[str, str] = {"train": "rotated in place", "spread-fixed": "spread, one yaw", "spread-any": "spread, any yaw"}


#: What may differ, beside the setting compared, between the variants of one comparison group:
#: what is only a name or a selection of cells.
_GROUP_FREE = ("name", "description", "tasks", "seeds", "splits")


def groups_along(summary: dict, setting: str, reference) -> list[tuple[dict, dict]]:
    """(reference variant, value -> variant) for every variant whose ``setting`` (a
    :class:`Variant` field; unset reads as ``reference``) is not ``reference`` and whose every
    other setting (frame, start, arm, spread, policy, held grasps, evaluation condition, ...)
    equals a variant's at ``reference``: the two are one group of the comparison (Fig. 3 along
    ``demos_split``, Fig. 6b along ``demos``). The reference maps to itself under ``reference``."""
    variants = summary["config"]["variants"]
    value = lambda v: reference if v.get(setting) is None else v[setting]
    key = lambda v: json.dumps({k: x for k, x in v.items() if k not in (*_GROUP_FREE, setting)}, sort_keys=True)
    references = {}
    for v in variants:
        if value(v) == reference:
            references.setdefault(key(v), v)
    groups: dict[str, tuple[dict, dict]] = {}
    for v in variants:
        if value(v) != reference and key(v) in references:
            ref = references[key(v)]
            groups.setdefault(ref["name"], (ref, {reference: ref}))[1].setdefault(value(v), v)
    return list(groups.values())


def fig3_groups(summary: dict) -> list[tuple[dict, dict[str, dict]]]:
    """Fig. 3: (the rotated-in-place variant, training set -> that set's variant) for every
    variant trained on a spread set whose other settings equal one trained on the ``train``
    split (:func:`groups_along`); one row of the table per group, sub-task and split."""
    return [(ref, {s: v for s, v in sets.items() if s in FIG3_SETS})
            for ref, sets in groups_along(summary, "demos_split", "train")]


def _fig3_rows(summary: dict) -> list[tuple[str, str, dict, dict[str, dict]]]:
    """(sub-task, split, rotated-in-place variant, training set -> pooled row) where a spread set has a row."""
    cells = {(r["variant"], r["task"], r["split"]): r for r in summary["rows"]}
    out = []
    for twin, sets in fig3_groups(summary):
        for task, split in dict.fromkeys((r["task"], r["split"]) for r in summary["rows"]
                                         if r["variant"] in {v["name"] for v in sets.values()}):
            rows = {s: cells[(v["name"], task, split)] for s, v in sets.items() if (v["name"], task, split) in cells}
            if set(rows) - {"train"}:
                out.append((task, split, twin, rows))
    return sorted(out, key=lambda x: (x[0], x[1] != "ood", x[2]["frame"]))


def fig3_markdown(summary: dict) -> str:
    """Fig. 3: per sub-task, split and frame, success pooled over the training seeds (Wilson
    interval, per seed) for each training set, the variants named, and the set(s) with the
    highest rate. The paper's claim holds where the oriented frame is the only one at its best
    with the object rotated in place."""
    sets = list(FIG3_SETS)
    lines = ["| sub-task | split | frame | " + " | ".join(FIG3_SETS[s] for s in sets) + " | best | variants |",
             "|---|---|---|" + "---|" * len(sets) + "---|---|"]
    for task, split, twin, rows in _fig3_rows(summary):
        cols = []
        for s in sets:
            r = rows.get(s)
            cols.append("—" if r is None else f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}] "
                        f"({r['successes']}/{r['episodes']}; {' / '.join(_pct(x) for x in r['per_seed'].values())})")
        top = max(r["success_rate"] for r in rows.values())
        best = ", ".join(FIG3_SETS[s] for s in sets if s in rows and rows[s]["success_rate"] == top)
        names = ", ".join(rows[s]["variant"] for s in sets if s in rows)
        lines.append(f"| {task} | {split.upper()} | {twin['frame']} | " + " | ".join(cols) + f" | {best} | {names} |")
    return "\n".join(lines)


def plot_fig3(summary: dict, path: str) -> bool:
    """Fig. 3 as bars: one panel per sub-task and split, a group of bars per frame (one per
    training set, Wilson intervals, per-seed rates as dots). False (nothing drawn) without rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels: dict[tuple[str, str], list] = {}
    for task, split, twin, rows in _fig3_rows(summary):
        panels.setdefault((task, split), []).append((twin["frame"], rows))
    if not panels:
        return False
    colours = dict(zip(FIG3_SETS, ("#4c72b0", "#dd8452", "#55a868")))
    fig, axes = plt.subplots(1, len(panels), figsize=(0.8 + 3.4 * len(panels), 3.4), squeeze=False)
    for ax, ((task, split), groups) in zip(axes[0], panels.items()):
        for i, (frame, rows) in enumerate(groups):
            for j, s in enumerate(FIG3_SETS):
                r = rows.get(s)
                if r is None:
                    continue
                x = i + (j - 1) * 0.27
                ax.bar(x, r["success_rate"], 0.25, color=colours[s], label=FIG3_SETS[s] if i == 0 else None)
                ax.errorbar(x, r["success_rate"], [[r["success_rate"] - r["ci_low"]], [r["ci_high"] - r["success_rate"]]],
                            color="k", capsize=2, lw=1)
                ax.scatter([x] * len(r["per_seed"]), list(r["per_seed"].values()), s=8, color="k", zorder=3)
        ax.set_xticks(range(len(groups)))
        ax.set_xticklabels([f for f, _ in groups], fontsize=8)
        ax.set_ylim(0, 1.05)
        ax.set_title(f"{task}, {split.upper()}", fontsize=9)
    axes[0][0].set_ylabel("success (pooled over seeds, 95% CI)")
    axes[0][0].legend(fontsize=7, title="demonstrations", title_fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _fig6b_rows(summary: dict) -> list[tuple[str, str, dict, dict[int, dict]]]:
    """(sub-task, split, the variant at the study's number of demonstrations, number -> pooled
    row) for every :func:`groups_along` ``demos`` group measured at two numbers or more."""
    cells = {(r["variant"], r["task"], r["split"]): r for r in summary["rows"]}
    out = []
    for ref, counts in groups_along(summary, "demos", summary["config"]["demos"]):
        names = {v["name"] for v in counts.values()}
        for task, split in dict.fromkeys((r["task"], r["split"]) for r in summary["rows"] if r["variant"] in names):
            rows = {n: cells[(v["name"], task, split)] for n, v in sorted(counts.items())
                    if (v["name"], task, split) in cells}
            if len(rows) >= 2:
                out.append((task, split, ref, rows))
    return sorted(out, key=lambda x: (x[0], x[1] != "ood", x[2]["frame"]))


def fig6b_markdown(summary: dict) -> str:
    """Fig. 6b: per sub-task, split and frame, success pooled over the training seeds (Wilson
    interval) against the number of demonstrations trained on."""
    rows = _fig6b_rows(summary)
    counts = sorted({n for *_, r in rows for n in r})
    lines = ["| sub-task | split | frame | " + " | ".join(f"{n} demonstrations" for n in counts) + " | variants |",
             "|---|---|---|" + "---|" * len(counts) + "---|"]
    for task, split, ref, r in rows:
        cols = ["—" if n not in r else f"{_pct(r[n]['success_rate'])} [{_pct(r[n]['ci_low'])}, {_pct(r[n]['ci_high'])}] "
                f"({r[n]['successes']}/{r[n]['episodes']})" for n in counts]
        lines.append(f"| {task} | {split.upper()} | {ref['frame']} | " + " | ".join(cols) +
                     f" | {', '.join(x['variant'] for x in r.values())} |")
    return "\n".join(lines)


def plot_fig6b(summary: dict, path: str) -> bool:
    """Fig. 6b as curves: success against the number of demonstrations (log axis), one panel
    per sub-task and split, a line per frame, Wilson intervals as bars. False without rows."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels: dict[tuple[str, str], list] = {}
    for task, split, ref, rows in _fig6b_rows(summary):
        panels.setdefault((task, split), []).append((f"{ref['frame']} ({ref['name']})", rows))
    if not panels:
        return False
    fig, axes = plt.subplots(1, len(panels), figsize=(0.8 + 3.4 * len(panels), 3.4), squeeze=False)
    for ax, ((task, split), lines) in zip(axes[0], panels.items()):
        for label, rows in lines:
            x = list(rows)
            y = [r["success_rate"] for r in rows.values()]
            err = [[r["success_rate"] - r["ci_low"] for r in rows.values()], [r["ci_high"] - r["success_rate"] for r in rows.values()]]
            ax.errorbar(x, y, err, marker="o", capsize=2, lw=1, label=label)
        ax.set_xscale("log")
        ax.set_xticks(sorted({n for _, rows in lines for n in rows}))
        ax.set_xticklabels([str(n) for n in sorted({n for _, rows in lines for n in rows})], fontsize=7)
        ax.set_xlabel("demonstrations")
        ax.set_ylim(0, 1.05)
        ax.set_title(f"{task}, {split.upper()}", fontsize=9)
        ax.legend(fontsize=6, loc="lower right")
    axes[0][0].set_ylabel("success (pooled over seeds, 95% CI)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def _on_seeds(row: dict | None, seeds) -> dict | None:
    """A pooled row restricted to ``seeds`` (every cell of a study row has the same episodes), or None."""
    if row is None or not set(seeds) <= set(row["per_seed"]):
        return None
    per_cell = row["episodes"] / len(row["per_seed"])
    k = round(sum(row["per_seed"][s] * per_cell for s in seeds))
    n = round(per_cell * len(seeds))
    lo, hi = wilson_interval(k, n)
    return {"successes": k, "episodes": n, "success_rate": k / n, "ci_low": lo, "ci_high": hi}


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def study_markdown(summary: dict) -> str:
    """One row per variant and sub-task: IND and OOD pooled over seeds with Wilson
    intervals, the per-seed rates, and OOD failures (joint limit / out of distribution /
    tracking error)."""
    from acpl.policy import LEGACY_ARM

    cells = {(r["variant"], r["task"], r["split"]): r for r in summary["rows"]}
    keys = list(dict.fromkeys((r["variant"], r["task"]) for r in summary["rows"]))
    desc = {v["name"]: v for v in summary["config"]["variants"]}
    lines = ["| variant | frame | start | policy | sub-task | IND (95% CI) | IND per seed | OOD (95% CI) | "
             "OOD per seed | OOD failures (jl/ood/te: why) | final train loss per seed | s / episode |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, task in keys:
        v = desc[name]
        parts = []
        for split in ("ind", "ood"):
            r = cells.get((name, task, split))
            if r is None:
                parts += ["—", "—"]
                continue
            parts.append(f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}] "
                         f"({r['successes']}/{r['episodes']})")
            parts.append(" / ".join(_pct(x) for x in r["per_seed"].values()))
        r = cells.get((name, task, "ood"))
        fl = "—" if r is None else "/".join(str(r["failures"][c]) for c in FAILURE_CLASSES)
        if r is not None and r.get("reasons"):  # the paper's classes, then what ended the episodes (a tip is no OOD)
            fl += ": " + ", ".join(f"{k.replace('_', ' ')} {n}" for k, n in
                                   sorted(r["reasons"].items(), key=lambda kv: (-kv[1], kv[0])))
        pol = ", ".join(f"{k}={v2}" for k, v2 in v["policy"].items()) or "defaults"
        if v.get("checkpoints"):
            pol = f"{v['checkpoints']}'s policies, {pol}"
        if v.get("teacher"):
            pol = f"{v['teacher']} distilled ({', '.join(f'{k}={x}' for k, x in v['distil'].items())}), {pol}"
        secs = [x["seconds_per_episode"] for sp in ("ind", "ood") if (x := cells.get((name, task, sp)))
                and x.get("seconds_per_episode") is not None]
        sec = f"{sum(secs) / len(secs):.1f}" if secs else "—"
        losses = (cells.get((name, task, "ind")) or r or {}).get("train_loss_per_seed", {})
        loss = " / ".join("—" if x is None else f"{x:.3f}" for x in losses.values()) or "—"
        start = v["start"] if v.get("arm", LEGACY_ARM) == LEGACY_ARM else f"{v['start']}, {v['arm']} arm"
        if v.get("demos_split", "train") != "train":
            start += f", demonstrations {v['demos_split']}"
        if v.get("demos"):
            start += f", {v['demos']} demonstrations"
        if v.get("held_turn"):
            start += ", grasps turned {:g} to {:g} deg".format(*v["held_turn"])
        if v.get("held_depth"):
            start += ", {:g}-{:g} mm shallower".format(*v["held_depth"])
        if v.get("held_tilt"):
            start += ", tilted {:g} to {:g} deg".format(*v["held_tilt"])
        if _condition(v):
            start += f", {_condition(v)}"
        lines.append(f"| {name} | {v['frame']} | {start} | {pol} | {task} | {parts[0]} | {parts[1]} | "
                     f"{parts[2]} | {parts[3]} | {fl} | {loss} | {sec} |")
    return "\n".join(lines)


def table1_variants(column: str | list[str]) -> list[str]:
    """The variants a ``table1`` column names, in the order a row looks for its cells."""
    return [column] if isinstance(column, str) else list(column)


def table1_markdown(summary: dict) -> str:
    """Table 1 from the study's cells: one row per sub-task, for each column of the
    config's ``table1`` (a frame -> its variant) the pooled IND and OOD success with the
    number of episodes and training seeds, and the paper's (real robot, 11 trials) beside."""
    from acpl.reproduce import PAPER_TABLE1

    columns = {col: table1_variants(v) for col, v in (summary["config"].get("table1") or {}).items()}
    cells = {(r["variant"], r["task"], r["split"]): r for r in summary["rows"]}
    head = " | ".join(f"{col} ({' / '.join(f'`{n}`' for n in names)}) IND / OOD | paper" for col, names in columns.items())
    lines = [f"| sub-task | {head} |", "|---|" + "---|---|" * len(columns)]
    for task in summary["config"]["tasks"]:
        parts = []
        for col, names in columns.items():
            name = next((n for n in names if any((n, task, sp) in cells for sp in ("ind", "ood"))), names[0])
            ind, ood = (cells.get((name, task, sp)) for sp in ("ind", "ood"))
            if ind is None and ood is None:
                parts.append("—")
            else:
                seeds = len((ind or ood)["per_seed"])
                shown = [f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}]" if r else "—"
                         for r in (ind, ood)]
                n = "/".join(str(r["episodes"]) for r in (ind, ood) if r)
                which = f"`{name}`, " if len(names) > 1 else ""
                parts.append(f"{shown[0]} / {shown[1]} ({which}n {n}, {seeds} seed{'s' if seeds > 1 else ''})")
            paper = PAPER_TABLE1.get(task, {}).get(col)
            parts.append("—" if paper is None else f"{_pct(paper[0])} / {_pct(paper[1])}")
        lines.append(f"| {task} | " + " | ".join(parts) + " |")
    return "\n".join(lines)


def plot_study(summary: dict, path: str) -> None:
    """Bars of pooled IND and OOD success per variant, one panel per sub-task, with
    Wilson intervals and the per-seed rates as dots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = summary["rows"]
    if not rows:
        return
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    fig, axes = plt.subplots(1, len(tasks), figsize=(1.2 + 0.9 * len(variants) * len(tasks), 3.6), squeeze=False)
    cells = {(r["variant"], r["task"], r["split"]): r for r in rows}
    for ax, task in zip(axes[0], tasks):
        for j, split in enumerate(("ind", "ood")):
            xs = np.arange(len(variants)) + (j - 0.5) * 0.38
            for x, v in zip(xs, variants):
                r = cells.get((v, task, split))
                if r is None:
                    continue
                ax.bar(x, r["success_rate"], 0.36, color=("#4c72b0", "#dd8452")[j], label=split.upper() if v == variants[0] else None)
                ax.errorbar(x, r["success_rate"], [[r["success_rate"] - r["ci_low"]], [r["ci_high"] - r["success_rate"]]],
                            color="k", capsize=2, lw=1)
                ax.scatter([x] * len(r["per_seed"]), list(r["per_seed"].values()), s=8, color="k", zorder=3)
        ax.set_xticks(range(len(variants)))
        ax.set_xticklabels(variants, rotation=35, ha="right", fontsize=7)
        ax.set_ylim(0, 1.05)
        ax.set_title(task, fontsize=9)
        ax.axhline(0.9, color="grey", lw=0.6, ls="--")
    axes[0][0].set_ylabel("success (pooled over seeds, 95% CI)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


__all__ = ["START_MODES", "StudyConfig", "StudyConfigError", "Variant", "load_config", "report_study", "run_study", "summarise",
           "study_markdown", "plot_study"]
