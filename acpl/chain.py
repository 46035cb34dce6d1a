"""Long-horizon tasks: sub-policies chained by their own predicted progress (Fig. 5).

A composition is an ordered list of sub-tasks. The runtime runs one sub-policy
until the progress it predicts passes that sub-policy's threshold (chosen from
validation episodes when it was trained, stored in its config.json), then hands
over: the observation history is cleared and the next task frame is anchored
anew (tool position now, the next task's reference point). No key press and no
pause. The simulator only *judges*: a sub-task counts as done if its success
predicate held at some step of its segment; it never decides a hand-over (but
under the ``oracle`` rule below).

The hand-over rule (:class:`Handover`): the progress must pass the threshold on
``hold`` executed actions in a row, by default :data:`DEFAULT_HOLD` (one executed
chunk); ``hold=PAPER_HOLD, delay=PAPER_DELAY`` is the paper's rule, the first such action;
``rest`` also waits for the tool to come to rest; ``delay`` runs the sub-policy that
many actions longer once the condition is met, by default :data:`DEFAULT_DELAY`;
``margin`` lets the hold's later actions pass a lower level (hysteresis), by default
:data:`DEFAULT_MARGIN`. ``oracle``
hands over when the simulator's success check holds, a
diagnostic that measures the sub-policies as chained without the progress head (no
robot has that check, so it is never a result of the method).

A sub-policy that does not reach its threshold within its sub-task's time limit,
or that trips a failure (joint limit, object tipped or dropped), ends the
episode with the failure class ``CLASS@SUB-TASK``, e.g.
``out_of_distribution@pour-tea``.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from acpl.errors import InputError, MissingError
from acpl.geometry import invert_pose
from acpl.outcome import Outcome, Reason
from acpl.progress import progress_bar
from acpl.runtime import Policy, SafetyFilter, run_policy
from acpl.sim.env import TeaEnv
from acpl.sim.scene import DEFAULT_ARM
from acpl.sim.tasks import (
    OOD_REGION,
    TABLE_LAYOUT,
    PickSpoon,
    RotateGrasp,
    _tool_start,
    facing_yaw,
    get_task,
    jittered_place,
    ood_place,
    spoon_in_basin,
)
from acpl.sim.objects import GRASP_SITES
from acpl.sim.world import StartState, World

COMPOSITIONS: dict[str, tuple[str, ...]] = {
    "cup-rearrangement": ("rotate-grasp-cup", "place-cup-on-saucer"),
    "utilise-teapot": ("rotate-grasp-teapot", "pour-tea", "place-teapot"),
    "add-sugar": ("pick-spoon", "stir-spoon"),
    "serve-tea": ("rotate-grasp-cup", "place-cup-on-saucer", "rotate-grasp-teapot", "pour-tea", "place-teapot",
                  "pick-spoon", "stir-spoon"),
}
#: The splits a composition starts from (the Fig. 3 training sets are single sub-tasks' only).
COMPOSITION_SPLITS = ("train", "ind", "ood")
#: Footprint radius (m) of each object on the table, for OOD placements that do not overlap.
FOOTPRINT = {"cup": 0.065, "saucer": 0.075, "teapot": 0.09, "coaster": 0.08, "basin": 0.055}
#: Five objects do not fit apart in the sub-tasks' OOD region: serve-tea spreads wider.
SERVE_OOD_REGION = ((0.33, 0.66), (-0.32, 0.32))


def get_composition(name: str) -> tuple[str, ...]:
    if name not in COMPOSITIONS:
        raise InputError(f"unknown composition {name!r}; available: {', '.join(COMPOSITIONS)}")
    return COMPOSITIONS[name]


def composition_objects(name: str) -> tuple[str, ...]:
    objs: list[str] = []
    for t in get_composition(name):
        objs += [o for o in get_task(t).objects if o not in objs]
    return tuple(objs)


def _table_objects(name: str) -> list[str]:
    """Objects that stand on the table at the start (the spoon stands in its basin)."""
    return [o for o in composition_objects(name) if o != "spoon"]


def _nominal(name: str, obj: str) -> np.ndarray:
    # The cup starts where its first sub-task trained it: at the saucer's place when
    # the composition has no cup rotation (pour and stir trained it there).
    if obj == "cup" and "rotate-grasp-cup" not in get_composition(name):
        return np.array(TABLE_LAYOUT["saucer"])
    return np.array(TABLE_LAYOUT[obj])


def sample_start(name: str, split: str, rng: np.random.Generator, max_tries: int = 200) -> StartState:
    """All of a composition's objects placed, the tool at home, nothing held.

    ``train``/``ind``: every object at its training place (``TABLE_LAYOUT``) with a
    few mm of jitter, yaws as its sub-tasks sample them. ``ood``: every object
    anywhere in ``OOD_REGION`` (``SERVE_OOD_REGION`` for more than three) at least ``OOD_MIN_DISTANCE`` from its training place,
    no two footprints overlapping, so relative placements vary too.
    """
    if split not in COMPOSITION_SPLITS:
        raise InputError(f"a composition starts from split {', '.join(COMPOSITION_SPLITS)}, not {split!r}")
    tasks = get_composition(name)
    objs = _table_objects(name)
    region = OOD_REGION if len(objs) <= 3 else SERVE_OOD_REGION
    for _ in range(max_tries):
        xy: dict[str, np.ndarray] = {}
        for o in objs:
            nominal = _nominal(name, o)
            if split != "ood":
                xy[o] = jittered_place(nominal, rng)
                continue
            p = ood_place(nominal, rng, region, tries=200,  # anywhere free, far enough from its place
                          free=lambda p, o=o: all(np.linalg.norm(p - q) >= FOOTPRINT[o] + FOOTPRINT[k] for k, q in xy.items()))
            if p is None:
                break  # boxed in: place everything again
            xy[o] = p
        if len(xy) == len(objs):
            break
    else:
        raise RuntimeError(f"no OOD placement of {objs} found in {max_tries} tries")
    placed, poses = {}, {}
    for o, p in xy.items():
        yaw = rng.uniform(-np.pi, np.pi)
        grasp = {"cup": "rotate-grasp-cup", "teapot": "rotate-grasp-teapot"}.get(o)
        if grasp in tasks:  # handle turned away, as its rotate-grasp sub-task samples it
            yaw = facing_yaw(p) + rng.uniform(-RotateGrasp.YAW_RANGE, RotateGrasp.YAW_RANGE)
        placed[o] = (float(p[0]), float(p[1]), float(yaw))
    if "spoon" in composition_objects(name):
        b = xy["basin"]
        poses["spoon"] = spoon_in_basin(b, facing_yaw(b) + rng.uniform(-PickSpoon.YAW_RANGE, PickSpoon.YAW_RANGE))
    return StartState(_tool_start(rng), 0.0, placed, poses=poses, meta={"composition": name, "split": split})


def make_env(name: str, split: str, start: str = "approach", arm: str = DEFAULT_ARM,
             perception: str = "truth") -> TeaEnv:
    """An environment whose world holds every object of the composition; ``start`` is
    the start mode of each sub-task (its approach runs at every hand-over), ``arm`` the
    arm's joint gains (``acpl.sim.scene.ARM_GAINS``), ``perception`` where every sub-task's
    affordance frame comes from (``acpl.perception.sources.PERCEPTION``: one tracker follows
    all the composition's objects through the chain; ``aruco`` puts stickers on them)."""
    from acpl.perception.sources import tracker_factory, wants_markers

    tasks = get_composition(name)
    factory = tracker_factory(perception)
    world = World(composition_objects(name), arm=arm, markers=wants_markers(perception))
    return TeaEnv(tasks[0], split, world=world, start=start, perception=factory)


#: Hand-over rules: ``progress`` (the policy's own predicted progress), ``done`` (the
#: policy's done detector, :mod:`acpl.done`: P(done) from the state history without the
#: clock, against its threshold) or ``oracle`` (the simulator's success check: a diagnostic
#: upper bound, not the method).
HANDOVER_RULES = ("progress", "done", "oracle")
#: The paper's hand-over: the first executed action whose progress passes the threshold.
PAPER_HOLD = 1
#: The default hand-over waits for one executed chunk (8 actions) past the threshold. Measured on
#: the ``default`` sub-policies, 2 seeds x 25 chains, paired with the paper's rule (docs/chains, session 17):
#: cup-rearrangement IND 80% / 80%, OOD 70% -> 82%; utilise-teapot IND 44% -> 58%, OOD 16% -> 28%.
DEFAULT_HOLD = 8
#: The default hand-over then runs the sub-policy two executed chunks (16 actions) longer: the oracle showed most
#: hand-overs that come before the task is done come a few steps early. Measured with the default hold on the
#: library's sub-policies, training seeds 0-2, 25 fresh chains a cell (seeds 1100-1124), paired (docs/chains,
#: sessions 31-32). The paper's rule runs no delay (:data:`PAPER_DELAY`).
DEFAULT_DELAY = 16
PAPER_DELAY = 0
#: The default hold's actions after its first need only pass the threshold less 0.05: within an executed chunk the
#: predicted progress rises about 0.01 an action and each new chunk starts lower, so a sub-task done since long
#: could pass the threshold on a chunk's later actions and never on 8 in a row. Measured with the default hold and
#: delay on the library's sub-policies, training seeds 0-2, cup-rearrangement on chain seeds 1100-1124 and
#: 1200-1224, paired: +13 / -2 chains (docs/chains, sessions 32-33; utilise-teapot and add-sugar at seed 0: 0 / -1,
#: 0 / 0). With a hold of 1 (the paper's rule) a margin has nothing to act on; it is stored as :data:`PAPER_MARGIN`.
DEFAULT_MARGIN = 0.05
PAPER_MARGIN = 0.0
#: With ``repose``, a sub-task after the first that starts with an empty gripper ends its approach by bringing the arm,
#: in joint space, to the posture a start from the episode's home has at the pre-pose (``TeaEnv.repose``): that is
#: where such a sub-task's demonstrations begin, and the 7-joint arm leaves the sub-tasks before it in other
#: postures for the same tool pose. It removes the probed joint limits of serve-tea's teapot push, but over
#: serve-tea OOD at training seeds 0-2 (75 chains, paired) it finished 22 chains against 25 without (3 / 6), with as
#: many joint limits at the sub-tasks it reposes (5 / 5), and 38 of 98 reposes were not made (the postures on
#: different branches of the arm): off by default (docs/chains, session 34). The paper's rule never reposes.
DEFAULT_REPOSE = False
PAPER_REPOSE = False
#: With ``lift``, every hand-over's approach that starts below its pre-pose first rises straight up to the pre-pose's
#: height, then moves there (``TeaEnv.approach``): a chain hands over with the tool at the last sub-task's object, and
#: the straight line from there swept a held teapot or cup through serve-tea's basin and spoon. A single sub-task's
#: start, at home, is at that height: only chains change. Measured under a rule written before its chains ran, on the
#: library's sub-policies, training seeds 0-2, chain seeds 1100-1124, paired with the straight approach (docs/chains,
#: session 38): serve-tea OOD 37 / 75 against 29 / 75 (14 / 6), utilise-teapot OOD 63 / 75 against 62 / 75 (2 / 1);
#: at seed 0 cup-rearrangement 21 / 25 both (0 / 0). The default since session 38; the paper's rule does not lift.
DEFAULT_LIFT = True
PAPER_LIFT = False


@dataclass(frozen=True)
class Handover:
    """When a chain moves on from a sub-task. ``rule`` is one of :data:`HANDOVER_RULES`;
    with ``progress`` (or ``done``), ``hold`` executed actions in a row must pass the sub-policy's
    threshold (or its detector's) (:data:`PAPER_HOLD`, 1: the first one, the paper's rule; :data:`DEFAULT_HOLD`,
    8: a whole executed chunk, when ``hold`` is not given). ``rest`` (m, optional): the hand-over
    also waits until the tool has come to rest, its last ``hold`` executed targets within ``rest``
    of each other's first with one gripper command (:func:`acpl.runtime.at_rest`), so that a
    sub-policy running later than its demonstrations finishes its motion before the next one
    takes over. ``delay`` (executed actions; :data:`DEFAULT_DELAY` when not given, :data:`PAPER_DELAY`, 0,
    for the paper's rule): once that condition is met the sub-policy runs this many more actions
    before the hand-over, whatever its progress does meanwhile. ``margin`` (progress;
    :data:`DEFAULT_MARGIN` when not given, :data:`PAPER_MARGIN`, 0, with a hold of 1): hysteresis, the
    hold starts on an action past the threshold and its following actions need only pass the
    threshold less ``margin`` (within an executed chunk the predicted progress rises from its first
    action to its last). ``repose`` (:data:`DEFAULT_REPOSE`, off, when not given; :data:`PAPER_REPOSE` with the
    paper's hold of 1): a sub-task after the first that starts with an empty gripper ends its approach
    with the arm in the posture of a start from home (``TeaEnv.repose``). The ``oracle`` rule takes no hold
    (it is stored as 1), no rest, no delay (stored as 0) and no margin (stored as 0); it reposes as the default
    does (the repose is how a sub-task starts, not when the last one ends)."""

    rule: str = "progress"
    hold: int | None = None
    rest: float | None = None
    delay: int | None = None
    margin: float | None = None
    repose: bool | None = None
    lift: bool | None = None

    def __post_init__(self) -> None:
        if self.rule not in HANDOVER_RULES:
            raise InputError(f"hand-over rule {self.rule!r} is not one of {', '.join(HANDOVER_RULES)}")
        if self.hold is None:
            object.__setattr__(self, "hold", 1 if self.rule == "oracle" else DEFAULT_HOLD)
        if isinstance(self.hold, bool) or not isinstance(self.hold, int) or self.hold < 1:
            raise InputError(f"hand-over hold must be a whole number of actions, at least 1, got {self.hold!r}")
        if self.rule == "oracle" and self.hold != 1:
            raise InputError("the oracle hand-over takes no hold (it hands over on the simulator's success)")
        if self.rest is not None:
            if isinstance(self.rest, bool) or not isinstance(self.rest, (int, float)) or not 0 < self.rest < 1:
                raise InputError(f"hand-over rest must be a distance in metres, above 0 and below 1, got {self.rest!r}")
            if self.rule == "oracle":
                raise InputError("the oracle hand-over takes no rest (it hands over on the simulator's success)")
            object.__setattr__(self, "rest", float(self.rest))
        if self.delay is None:
            object.__setattr__(self, "delay", 0 if self.rule == "oracle" else DEFAULT_DELAY)
        if isinstance(self.delay, bool) or not isinstance(self.delay, int) or self.delay < 0:
            raise InputError(f"hand-over delay must be a whole number of actions, 0 or more, got {self.delay!r}")
        if self.rule == "oracle" and self.delay:
            raise InputError("the oracle hand-over takes no delay (it hands over on the simulator's success)")
        if self.margin is None:
            object.__setattr__(self, "margin", PAPER_MARGIN if self.rule == "oracle" or self.hold == 1 else DEFAULT_MARGIN)
        if isinstance(self.margin, bool) or not isinstance(self.margin, (int, float)) or not 0 <= self.margin < 1:
            raise InputError(f"hand-over margin must be a progress level, 0 or more and below 1, got {self.margin!r}")
        if self.rule == "oracle" and self.margin:
            raise InputError("the oracle hand-over takes no margin (it hands over on the simulator's success)")
        object.__setattr__(self, "margin", float(self.margin))
        if self.repose is None:
            object.__setattr__(self, "repose", PAPER_REPOSE if self.rule != "oracle" and self.hold == PAPER_HOLD
                               else DEFAULT_REPOSE)
        if not isinstance(self.repose, bool):
            raise InputError(f"hand-over repose must be true or false, got {self.repose!r}")
        if self.lift is None:
            object.__setattr__(self, "lift", PAPER_LIFT if self.rule != "oracle" and self.hold == PAPER_HOLD
                               else DEFAULT_LIFT)
        if not isinstance(self.lift, bool):
            raise InputError(f"hand-over lift must be true or false, got {self.lift!r}")

    def describe(self) -> str:
        repose = (" repose" if self.repose else "") + (" lift" if self.lift else "")
        if self.rule == "oracle":
            return "oracle" + repose
        rest = "" if self.rest is None else f" rest {self.rest * 1000:g} mm"
        delay = f" +{self.delay}" if self.delay else ""
        margin = f" margin {self.margin:g}" if self.margin else ""
        return (self.rule if self.hold == 1 else f"{self.rule} x{self.hold}") + margin + rest + delay + repose


@dataclass
class ChainResult:
    success: bool
    failure: str | None  # None or "CLASS@SUB-TASK"
    reached: list[str]  # sub-tasks started, in order
    done: list[str]  # sub-tasks whose success predicate held during their segment
    steps: int
    reason: str | None = None  # None or "REASON@SUB-TASK" (acpl.outcome.Reason)
    #: per segment: (sub-task, the predicted progress of every executed action)
    progress: list[tuple[str, list[float]]] = field(default_factory=list)
    #: per segment: (sub-task, its done detector's P(done) after every executed step); only under the ``done`` rule
    done_signal: list[tuple[str, list[float]]] = field(default_factory=list)
    #: per segment of a sub-task that starts holding an object: (sub-task, ``T_tool_grasp``, where the object's
    #: grasp site sits in the tool frame as the sub-policy takes over; compare with its training starts)
    in_hand: list[tuple[str, np.ndarray]] = field(default_factory=list)
    #: per segment after the first that starts with an empty gripper, under ``Handover.repose``: (sub-task, the
    #: repose's largest joint move in rad, or None where none was made: see ``TeaEnv.repose``)
    reposed: list[tuple[str, float | None]] = field(default_factory=list)


def in_hand_pose(env: TeaEnv, obj: str) -> np.ndarray:
    """``T_tool_grasp``: the grasp site of ``obj`` (``GRASP_SITES``) in the tool frame, as it is now."""
    return invert_pose(env.world.robot.tool_pose()) @ env.world.site(GRASP_SITES[obj])


def check_chain(name: str, policies: Sequence[Policy], env: TeaEnv | None = None) -> tuple[str, ...]:
    """The sub-tasks of ``name`` if ``policies`` can drive them in one episode, else an
    :class:`InputError` naming what does not fit: one policy per sub-task, each trained on
    its own sub-task, and all on one arm and one start mode (those of ``env`` if given),
    since a chain runs on one robot with one start procedure at every hand-over. A policy
    that does not record its sub-task, arm or start mode (scripted ones) is not checked
    on that."""
    tasks = get_composition(name)
    if len(policies) != len(tasks):
        raise InputError(f"{name} has {len(tasks)} sub-tasks, got {len(policies)} policies")
    for task, policy in zip(tasks, policies):
        trained = getattr(policy, "task", None)
        if trained is not None and trained != task:
            raise InputError(f"{name}'s sub-task {task!r} was given a policy trained on {trained!r}")
    for attr, what in (("arm", "arms"), ("start_mode", "start modes")):
        seen = {t: getattr(p, attr) for t, p in zip(tasks, policies) if getattr(p, attr, None) is not None}
        if env is not None and seen:
            seen = {"the environment": getattr(env, attr), **seen}
        if len(set(seen.values())) > 1:
            listed = ", ".join(f"{k}: {v}" for k, v in seen.items())
            raise InputError(f"{name} runs on one {attr.replace('_', ' ')}, but its policies mix {what} ({listed})")
    return tasks


def done_detector_of(policy: Policy, task: str):
    """``policy``'s done detector (:mod:`acpl.done`), or an :class:`InputError` saying how to fit one."""
    detector = getattr(policy, "done_detector", None)
    if detector is None:
        raise InputError(f"the sub-policy for {task} has no done detector, which the 'done' hand-over needs: "
                         "fit one with `acpl fit-done CHECKPOINT DATA` (policies trained since session 18 have one)")
    return detector


def run_chain(env: TeaEnv, name: str, policies: Sequence[Policy], seed: int,
              safety: SafetyFilter | None = None, handover: Handover = Handover(),
              on_step: Callable[[TeaEnv, str], None] | None = None) -> ChainResult:
    """Run the composition ``name`` from its start for ``seed``; ``policies[i]``
    drives sub-task ``i`` and hands over when its progress passes
    ``policy.progress_threshold`` (on ``handover.hold`` actions in a row), or, with
    the ``oracle`` rule, when the simulator says the sub-task succeeded. The last
    segment ends on success, its threshold or its time limit, as a single
    sub-task's evaluation does. ``on_step(env, sub_task)`` runs after every executed
    step (rendering). :func:`check_chain` refuses policies that do not fit the chain or ``env``."""
    tasks = check_chain(name, policies, env)
    if handover.rule == "done":  # refused before the chain starts, not when its turn comes
        for task_name, policy in zip(tasks, policies):
            done_detector_of(policy, task_name)
    rng = np.random.default_rng([seed, 17])
    env.task = get_task(tasks[0])
    env.reset(seed=seed, options={"start": sample_start(name, env.split, rng)})
    reached, done, steps, progress, done_signal, in_hand, reposed = [], [], 0, [], [], [], []
    for i, (task_name, policy) in enumerate(zip(tasks, policies)):
        last = i == len(tasks) - 1
        task = get_task(task_name)
        if i:  # the reset began the first one
            repose = handover.repose and task.held is None
            env.begin(task, repose=repose, lift=handover.lift)
            if repose:
                reposed.append((task_name, env.reposed))
        reached.append(task_name)
        if i and task.held is not None:
            in_hand.append((task_name, in_hand_pose(env, task.held)))
        seen = {"success": False}

        def watch(e: TeaEnv, seen=seen, task_name=task_name) -> None:
            seen["success"] |= e.task.success(e.world, e.memo)
            if on_step is not None:
                on_step(e, task_name)

        # The last segment is judged like a single sub-task: it ends on success.
        oracle = handover.rule == "oracle"
        detector = done_detector_of(policy, task_name) if handover.rule == "done" else None
        stop = None if oracle else float(detector.threshold if detector is not None else policy.progress_threshold)
        r = run_policy(env, policy, seed, safety=safety, reset=False, on_step=watch, progress_stop=stop,
                       stop_on_success=last or oracle, progress_hold=handover.hold, done_detector=detector,
                       progress_rest=handover.rest, progress_delay=handover.delay,
                       progress_margin=handover.margin)
        steps += r.outcome.steps
        progress.append((task_name, list(r.progress)))
        if detector is not None:
            done_signal.append((task_name, list(r.done)))
        if seen["success"]:
            done.append(task_name)
        if last and seen["success"]:
            break
        handed_over = r.outcome.success if oracle else r.handed_over
        if not handed_over or not seen["success"]:
            # Handed over unfinished; done but never handed over; stuck (time out) or failed (joint limit, tipped).
            if handed_over:
                outcome = Outcome.failed(Reason.UNFINISHED, steps)
            elif seen["success"] and r.outcome.reason in (None, Reason.TIMED_OUT):
                outcome = Outcome.failed(Reason.NO_HAND_OVER, steps)
            else:
                outcome = r.outcome
            return ChainResult(False, f"{outcome.failure}@{task_name}", reached, done, steps,
                               reason=f"{outcome.reason}@{task_name}", progress=progress, done_signal=done_signal, in_hand=in_hand,
                               reposed=reposed)
    return ChainResult(True, None, reached, done, steps, progress=progress, done_signal=done_signal, in_hand=in_hand,
                       reposed=reposed)


def in_hand_summary(T_tool_grasp: np.ndarray) -> dict:
    """A held object's grasp as a chain cell stores it: ``p_mm`` (position in the tool frame, mm)
    and ``rotvec_deg`` (rotation vector, degrees)."""
    return {"p_mm": np.round(T_tool_grasp[:3, 3] * 1000, 2).tolist(),
            "rotvec_deg": np.round(np.degrees(Rotation.from_matrix(T_tool_grasp[:3, :3]).as_rotvec()), 2).tolist()}


def load_chain(checkpoints: str, name: str, frame: str = "oriented") -> list:
    """The sub-policies of ``name`` from ``checkpoints/TASK/FRAME/`` (the reproduction's
    layout) or, where ``checkpoints`` holds ``{task}``, from that pattern with each
    sub-task's name (a study's: ``OUT/checkpoints/VARIANT/{task}/s0``), each with the
    progress threshold stored in its config.json."""
    from acpl.policy import load

    policies, missing = [], []
    for task in get_composition(name):
        path = checkpoints.format(task=task) if "{task}" in checkpoints else os.path.join(checkpoints, task, frame)
        if not os.path.isfile(os.path.join(path, "config.json")):
            missing.append(path)
            continue
        policies.append(load(path))
    if missing:
        raise MissingError(f"{name} needs a checkpoint per sub-task; missing: {', '.join(missing)}")
    return policies


def evaluate_chain(name: str, policies: Sequence[Policy], split: str, episodes: int, seed: int,
                   progress: bool = True, env: TeaEnv | None = None, handover: Handover = Handover(),
                   perception: str = "truth") -> dict:
    """Run a composition on ``episodes`` seeds: success with a Wilson interval, failure
    classes (``CLASS@SUB-TASK``) and, per sub-task, how often it was reached and done.
    ``perception`` builds the environment (:func:`make_env`) when no ``env`` is given."""
    from collections import Counter

    from acpl.evaluate import wilson_interval

    if env is not None and perception != "truth":
        raise InputError(f"give an environment or a perception ({perception!r}), not both: the environment "
                         "holds its own tracker")
    env = env or make_env(name, split, start=getattr(policies[0], "start_mode", "home"),
                          arm=getattr(policies[0], "arm", DEFAULT_ARM), perception=perception)
    rows = []
    bar = progress_bar(range(seed, seed + episodes), desc=f"eval-task {name}/{split}", enabled=progress)
    for s in bar:
        r = run_chain(env, name, policies, s, handover=handover)
        rows.append({"seed": s, "success": r.success, "failure": r.failure, "reason": r.reason, "reached": r.reached,
                     "done": r.done, "steps": r.steps, "segment_steps": [len(p) for _, p in r.progress],
                     "in_hand": {t: in_hand_summary(T) for t, T in r.in_hand},
                     "reposed_deg": {t: None if a is None else round(float(np.rad2deg(a)), 1) for t, a in r.reposed}})
        bar.set_postfix(success=f"{np.mean([x['success'] for x in rows]):.0%}")
    k = sum(x["success"] for x in rows)
    lo, hi = wilson_interval(k, episodes)
    tasks = get_composition(name)
    return {
        "composition": name,
        "split": split,
        "handover": {"rule": handover.rule, "hold": handover.hold, "rest": handover.rest, "delay": handover.delay,
                     "margin": handover.margin, "repose": handover.repose, "lift": handover.lift},
        "perception": perception,
        "backend": sorted({p.network_backend(1) for p in policies if hasattr(p, "network_backend")}),
        "seed": seed,
        "episodes": episodes,
        "success_rate": k / episodes,
        "ci_low": lo,
        "ci_high": hi,
        "failures": dict(Counter(x["failure"] for x in rows if not x["success"])),
        "reasons": dict(Counter(x["reason"] for x in rows if not x["success"])),
        "reach_rate": {t: float(np.mean([t in x["reached"] for x in rows])) for t in tasks},
        "done_rate": {t: float(np.mean([t in x["done"] for x in rows])) for t in tasks},
        "per_episode": rows,
    }
