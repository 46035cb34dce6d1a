"""The closed loop: observe -> task frame -> policy -> decode -> safety filter -> robot.

Receding horizon: the policy predicts ``horizon`` (16) actions from the last
``n_obs`` (3) observations; the first ``n_action_steps`` (8) are executed at
10 Hz, then it predicts again. Actions are decoded with the frame of the
observation history they were predicted from.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from acpl import frames as F
from acpl.data import DECLARED, clocked
from acpl.errors import InputError
from acpl.geometry import invert_pose, mean_pose, rebase, step_towards, transform_points
from acpl.interface import CONTROL_PERIOD, GRIPPER_CLOSED, Perception, Robot
from acpl.outcome import Outcome, Reason
from acpl.sim.env import SimPerception, SimRobot, TeaEnv

#: Tracking loss: when the task's affordance has not been seen for HOLD_AFTER seconds the robot
#: holds still on its last command (no wild motion on a stale pose); still unseen after
#: LOST_TIMEOUT seconds, the episode ends as a tracking error. Seen again before, the policy resumes.
HOLD_AFTER = 0.25  # s
LOST_TIMEOUT = 1.5  # s


class Policy(Protocol):
    cfg: object

    def predict(self, states: np.ndarray, seed: int | None = None) -> np.ndarray: ...


@dataclass
class SafetyFilter:
    """Keeps commands inside the workspace and limits motion per 10 Hz step.

    ``low``/``high`` bound the target position (m, world frame); ``max_step`` and
    ``max_turn`` bound how far (m, rad) one command may move from the previous
    one; the gripper command is thresholded at 0.5 to {0, 1}.
    """

    low: tuple[float, float, float] = (0.15, -0.45, 0.005)
    high: tuple[float, float, float] = (0.8, 0.45, 0.45)
    max_step: float = 0.025
    max_turn: float = np.deg2rad(12.0)

    def __call__(self, T_world_target: np.ndarray, T_world_prev: np.ndarray, gripper: float) -> tuple[np.ndarray, float]:
        T = step_towards(T_world_prev, T_world_target, self.max_step, self.max_turn)
        T[:3, 3] = np.clip(T[:3, 3], self.low, self.high)
        return T, float(gripper >= GRIPPER_CLOSED)


@dataclass
class Rollout:
    outcome: Outcome
    tool_path: np.ndarray  # (T, 3) world positions
    progress: list[float] = field(default_factory=list)
    chunks: int = 0
    handed_over: bool = False  # ended because the hand-over signal passed progress_stop
    done: list[float] = field(default_factory=list)  # the done detector's P(done) after every executed step


def observe(env: TeaEnv) -> tuple[np.ndarray, np.ndarray, float]:
    obs = env.observation()
    return obs["T_world_tool"], obs["T_world_afford"], obs["gripper"]


def _hand_targets(T_world_target: np.ndarray, T_tool_site: np.ndarray | None) -> np.ndarray:
    """A chunk's decoded targets ``(n, 4, 4)`` as end-effector targets: themselves for a policy
    whose tool is the grasp point, :func:`acpl.frames.ee_targets` for one whose tool is a site
    on the held object (``T_tool_site``, the object's place in the hand)."""
    return T_world_target if T_tool_site is None else F.ee_targets(T_world_target, T_tool_site)


class _Seen(NamedTuple):
    """One observation of the loop's history (world = the robot's base frame)."""

    T_world_tool: np.ndarray
    T_world_afford: np.ndarray | None  # None while unseen
    gripper: float
    step: int  # executed steps since the sub-task began
    T_world_site: np.ndarray | None  # the tool's site on the held object (PolicyConfig.tool_site)
    T_world_held: np.ndarray | None  # the held site the state shows (PolicyConfig.held_site)
    T_odom_base: np.ndarray | None = None  # where a moving base stood when this was seen (its odometry)

    def in_base_now(self, T_odom_base_now: np.ndarray | None) -> "_Seen":
        """This observation in the base's frame as it stands now (``T_odom_base_now``): its poses stay
        where they were in the room. Unchanged on a fixed base (no odometry)."""
        if self.T_odom_base is None or T_odom_base_now is None:
            return self
        move = lambda T: None if T is None else rebase(self.T_odom_base, T_odom_base_now, T)  # noqa: E731
        return self._replace(T_world_tool=move(self.T_world_tool), T_world_afford=move(self.T_world_afford),
                             T_world_site=move(self.T_world_site), T_world_held=move(self.T_world_held),
                             T_odom_base=T_odom_base_now)


class _Chunk(NamedTuple):
    """A predicted chunk kept for temporal ensembling, decoded into the world (the base's frame)."""

    step: int  # the executed step its first action is for
    T_world_ee: np.ndarray  # (horizon, 4, 4) hand targets
    gripper: np.ndarray  # (horizon,)
    progress: np.ndarray  # (horizon,)
    T_odom_base: np.ndarray | None  # where the base stood when it was predicted (a moving base)


def _ensembled(stored: deque, step: int, m: float, odometry) -> tuple[np.ndarray, float, float]:
    """ACT's temporal ensemble for executed step ``step``: the mean of every stored chunk's target for
    it (their targets moved by the base's motion since each was predicted), weighted ``exp(-m i)``
    with i = 0 the oldest; chunks whose horizon ended are dropped from ``stored``."""
    while stored and step - stored[0].step >= len(stored[0].T_world_ee):
        stored.popleft()
    T, g, p = [], [], []
    for c in stored:
        T_target = c.T_world_ee[step - c.step]
        T.append(T_target if c.T_odom_base is None else rebase(c.T_odom_base, odometry(), T_target))
        g.append(c.gripper[step - c.step])
        p.append(c.progress[step - c.step])
    w = np.exp(-m * np.arange(len(T)))
    return mean_pose(np.stack(T), w), float(w @ g / w.sum()), float(w @ p / w.sum())


def drive(robot: Robot, perception: Perception, policy: Policy, p_world_tool_start: np.ndarray,
          p_world_reference: np.ndarray, max_steps: int, safety: SafetyFilter | None = None,
          judge: Callable[[], Outcome] | None = None, seed: int = 0, progress_stop: float | None = None,
          on_step: Callable[[], None] | None = None, stop_on_success: bool = True,
          on_chunk: Callable[[np.ndarray, np.ndarray], None] | None = None, progress_hold: int = 1,
          base_compensation: bool = True, done_detector=None, progress_rest: float | None = None,
          progress_delay: int = 0, progress_margin: float = 0.0) -> Rollout:
    """Run ``policy`` on ``robot`` for at most ``max_steps`` control periods.

    ``p_world_tool_start`` is where the tool stood when the sub-task began and
    ``p_world_reference`` the sub-task's reference point (the oriented frames face
    one of them). ``judge()`` says how the episode stands after each step (the
    simulator's success and failure checks); without one, only the policy's progress
    passing ``progress_stop`` (a hand-over) on ``progress_hold`` executed actions in
    a row (1: the first that passes, the paper's rule), a refused command or the step
    budget end the loop; with ``progress_rest`` (m) the hand-over also waits until the
    tool has come to rest: the last ``progress_hold`` executed targets lie within
    ``progress_rest`` of the first of them, with one gripper command (:func:`at_rest`);
    with ``progress_delay`` the policy runs that many more executed actions once the
    hand-over's condition is met, and then hands over whatever its progress does meanwhile
    (at the step budget's end, if that comes first); with ``progress_margin`` the hold starts
    on an action past ``progress_stop`` and its following actions need only pass
    ``progress_stop - progress_margin`` (hysteresis: within an executed chunk the predicted
    progress rises from its first action to its last, so without it a hold of one chunk asks
    the chunk's first, lowest, action to pass).
    ``seed`` seeds the sampler's noise; ``on_step()`` runs after
    every step; ``on_chunk(T_world_ee, T_world_frame)`` gets every predicted chunk, its whole
    horizon decoded into the world, and the frame it was predicted in. The robot is
    stopped at the end. On a robot whose base moves (it has ``base_odometry()``, see
    :mod:`acpl.interface`) and with ``base_compensation``, each queued target is moved by
    the base's own motion since its chunk was predicted, so a chunk keeps its place in the
    world while the base drives under it, and each chunk's state sees its observation history,
    the frame's anchor and the affordance at the start where they were in the room (moved into
    the base's frame of now by the odometry of when each was seen); without, the targets ride
    along with the base and the history mixes base frames.
    With ``done_detector`` (:class:`acpl.done.DoneDetector`) the hand-over reads its P(done)
    after each executed step, against ``progress_stop``, instead of the policy's progress.
    A policy whose tool is a site on the held object (``PolicyConfig.tool_site``) sees it through
    ``perception.site`` and its targets reach the hand through the grasp at the chunk's last
    observation; one that shows a held site (``PolicyConfig.held_site``) sees it there too; the
    loop holds still while such a site is not seen.
    """
    cfg = policy.cfg
    safety = safety or SafetyFilter()
    anchor = F.frame_anchor(cfg.frame, p_world_tool_start, p_world_reference)
    hist: deque = deque(maxlen=cfg.n_obs)
    T_world_afford_start = None  # the affordance when first seen, for a policy that holds its frame there
    queue: deque = deque()
    ensemble = getattr(cfg, "temporal_ensemble", None)
    stored: deque = deque()  # with ensembling: every chunk whose horizon still covers a step to come
    since = cfg.n_action_steps  # steps executed since the last chunk was predicted
    path, progress, chunks = [robot.tool_pose()[:3, 3]], [], 0
    outcome = judge() if judge is not None else Outcome.running(0)
    grip = float(robot.gripper() >= GRIPPER_CLOSED)
    steps, above = 0, 0  # above: executed actions in a row whose progress passed progress_stop
    recent: deque = deque(maxlen=progress_hold)  # the last executed targets (position, gripper), for progress_rest
    due = None  # with progress_delay: the step at which the hand-over comes, once its condition was met
    odometry = getattr(robot, "base_odometry", None) if base_compensation else None
    T_odom_base_chunk = None  # where the base stood when the queued chunk was predicted

    site, held = getattr(cfg, "tool_site", None), getattr(cfg, "held_site", None)
    for setting, value in (("tool_site", site), ("held_site", held)):
        if value == DECLARED:
            raise InputError(f"the policy's {setting} is still 'declared': a trained policy holds the site its "
                             "recording declared (acpl.policy.resolve_config), or null")
    for name, setting, role in ((site, "tool_site", "tool is"), (held, "held_site", "state shows")):
        if name is not None and not callable(getattr(perception, "site", None)):
            raise InputError(f"the policy's {role} the held object's site {name!r} (PolicyConfig.{setting}), and "
                             f"{type(perception).__name__} cannot see it: give the perception source a site(name) method")

    def observe_now() -> _Seen:
        return _Seen(robot.tool_pose(), perception.affordance(), robot.gripper(), steps,
                     perception.site(site) if site is not None else None,
                     perception.site(held) if held is not None else None,
                     odometry() if odometry is not None else None)

    obs = observe_now()
    # On a moving base what the loop keeps (the anchor, the observation history, the affordance at the
    # start) stays where it was in the room: each chunk re-expresses it in the base's frame of now.
    T_odom_base_start = obs.T_odom_base
    afford_start: _Seen | None = None
    tracker = done_detector.tracker(anchor) if done_detector is not None else None
    p_done, dones = None, []
    try:
        for _ in range(max_steps):
            age = perception.age()
            if age > LOST_TIMEOUT:
                outcome = Outcome.failed(Reason.TRACKING_LOST, outcome.steps)
                break
            holding = age > HOLD_AFTER or obs.T_world_afford is None or (site is not None and obs.T_world_site is None) \
                or (held is not None and obs.T_world_held is None)
            if holding:  # tracking lost: hold still on the last command and wait for the object
                queue.clear()
                stored.clear()
                since = cfg.n_action_steps
                T_safe, prog = robot.last_command(), None
            else:
                if not hist:
                    hist.extend([obs] * cfg.n_obs)
                    afford_start = obs if cfg.hold_frame else None
                    if tracker is not None:  # the detector's frame holds where the sub-task began
                        tracker.update(obs.T_world_tool, obs.T_world_afford, obs.gripper)  # the start's base frame
                if since >= cfg.n_action_steps:  # a chunk every n_action_steps executed steps
                    now = obs.T_odom_base
                    seen = [h.in_base_now(now) for h in hist]
                    T_tool = np.stack([h.T_world_tool for h in seen])
                    T_aff = np.stack([h.T_world_afford for h in seen])
                    grips = np.array([h.gripper for h in seen])
                    anchor_now = anchor if anchor is None or now is None else \
                        transform_points(invert_pose(now) @ T_odom_base_start, anchor)
                    T_world_afford_start = None if afford_start is None else afford_start.in_base_now(now).T_world_afford
                    T_frame = F.frame_pose(cfg.frame, T_tool, T_aff, anchor_now, T_world_afford_start=T_world_afford_start)
                    T_shown = T_tool if site is None else np.stack([h.T_world_site for h in seen])
                    T_held = None if held is None else np.stack([h.T_world_held for h in seen])
                    states = F.encode_state(cfg.frame, T_frame, T_shown, T_aff, grips, round_afford=bool(cfg.round_afford),
                                            T_world_held=T_held)
                    if cfg.clock:
                        states = clocked(states, np.array([h.step for h in hist]) * CONTROL_PERIOD)
                    chunk = policy.predict(states, seed=seed * 7919 + chunks)
                    # A held site's targets become the hand's through the grasp as last seen.
                    T_tool_site = None if site is None else invert_pose(T_tool[-1]) @ T_shown[-1]
                    if on_chunk is not None:
                        on_chunk(_hand_targets(F.decode_action(T_frame, chunk)[0], T_tool_site), T_frame)
                    T_odom_base_chunk = now
                    if ensemble is None:
                        T_world_ee, g, p = F.decode_action(T_frame, chunk[: cfg.n_action_steps])
                        queue.extend(zip(_hand_targets(T_world_ee, T_tool_site), g, p))
                    else:
                        T_world_ee, g, p = F.decode_action(T_frame, chunk)
                        stored.append(_Chunk(steps, _hand_targets(T_world_ee, T_tool_site), g, p, T_odom_base_chunk))
                    chunks, since = chunks + 1, 0
                if ensemble is None:
                    T_target, g, prog = queue.popleft()
                    if T_odom_base_chunk is not None:  # the base moved since: T_base_now_target
                        T_target = rebase(T_odom_base_chunk, odometry(), T_target)
                else:
                    T_target, g, prog = _ensembled(stored, steps, ensemble, odometry)
                since += 1
                progress.append(float(prog))
                T_safe, grip = safety(T_target, robot.last_command(), g)
            ok = robot.command(T_safe, grip)
            recent.append((T_safe[:3, 3].copy(), float(grip)))
            steps += 1
            outcome = judge() if judge is not None else Outcome.running(steps)
            if not ok and outcome.failure is None:
                outcome = Outcome.failed(Reason.JOINT_LIMIT, outcome.steps)
            obs = observe_now()
            if not holding:
                hist.append(obs)
                if tracker is not None and obs.T_world_afford is not None:
                    then = obs.in_base_now(T_odom_base_start)  # the detector's frame: the base's as the sub-task began
                    p_done = tracker.update(then.T_world_tool, then.T_world_afford, obs.gripper)
                    dones.append(p_done)
            if on_step is not None:
                on_step()
            path.append(obs.T_world_tool[:3, 3])
            if outcome.failure is not None or (outcome.success and stop_on_success):
                break
            signal = prog if tracker is None else (p_done if not holding else None)
            level = None if progress_stop is None else progress_stop - (progress_margin if above else 0.0)
            above = above + 1 if signal is not None and level is not None and signal >= level else 0
            if due is None and above >= progress_hold and (progress_rest is None or at_rest(recent, progress_rest)):
                due = steps + progress_delay
            if due is not None and steps >= due:
                return Rollout(outcome, np.array(path), progress, chunks, handed_over=True, done=dones)
        if due is not None and outcome.failure is None:  # the budget ended a delay: the condition was met
            return Rollout(outcome, np.array(path), progress, chunks, handed_over=True, done=dones)
        if not outcome.success and outcome.failure is None:  # the step budget ran out
            outcome = Outcome.failed(Reason.TIMED_OUT, outcome.steps)
        return Rollout(outcome, np.array(path), progress, chunks, done=dones)
    finally:
        robot.stop()


def at_rest(recent: Sequence[tuple[np.ndarray, float]], tolerance: float) -> bool:
    """Whether the executed targets ``recent`` (``(p_world_target, gripper)``, positions in m)
    keep within ``tolerance`` (m) of the first of them, all with the first one's gripper command."""
    if not recent:
        return False
    p0, g0 = recent[0]
    return all(np.linalg.norm(p - p0) <= tolerance and g == g0 for p, g in recent)


def run_policy(env: TeaEnv, policy: Policy, seed: int, safety: SafetyFilter | None = None,
               max_steps: int | None = None, progress_stop: float | None = None,
               reset: bool = True, on_step=None, stop_on_success: bool = True, on_chunk=None,
               progress_hold: int = 1, base_compensation: bool = True, done_detector=None,
               progress_rest: float | None = None, progress_delay: int = 0,
               progress_margin: float = 0.0) -> Rollout:
    """Run ``policy`` in ``env`` from ``reset(seed)`` until success, failure or time out:
    :func:`drive` on the simulated robot, judged by the simulator.

    ``progress_stop`` ends the loop once the predicted progress passes it on
    ``progress_hold`` executed actions in a row (used when chaining sub-policies);
    the outcome is then judged as it stands. With ``stop_on_success=False`` the
    simulator's success check never ends the loop (a chain must hand over on the
    policy's own progress, not on the oracle's).
    ``on_step(env)`` is called after every executed step (rendering, logging);
    ``on_chunk``, ``base_compensation``, ``done_detector``, ``progress_rest``, ``progress_delay`` and
    ``progress_margin`` as in :func:`drive`.
    """
    if reset:
        env.reset(seed=seed)
    robot = SimRobot(env)
    return drive(robot, SimPerception(env), policy, env.p_world_tool_start, env.p_world_reference,
                 max_steps or int(env.task.time_limit / CONTROL_PERIOD), safety=safety, judge=lambda: robot.outcome,
                 seed=seed, progress_stop=progress_stop, on_step=None if on_step is None else (lambda: on_step(env)),
                 stop_on_success=stop_on_success, on_chunk=on_chunk, progress_hold=progress_hold,
                 base_compensation=base_compensation, done_detector=done_detector, progress_rest=progress_rest,
                 progress_delay=progress_delay, progress_margin=progress_margin)


class ReplayPolicy:
    """Replays a recorded episode's commands through the loop, in the global frame
    (where a world target is its own encoding). Tests and sanity checks use it."""

    def __init__(self, episode, n_obs: int = 3, horizon: int = 16, n_action_steps: int = 8):
        from acpl.policy import NO_SITES, PolicyConfig

        self.ep = episode
        self.cfg = PolicyConfig(frame="global", n_obs=n_obs, horizon=horizon, n_action_steps=n_action_steps,
                              **NO_SITES)
        self.t = 0

    def predict(self, states: np.ndarray, seed: int | None = None) -> np.ndarray:
        idx = np.clip(np.arange(self.t, self.t + self.cfg.horizon), 0, len(self.ep) - 1)
        self.t += self.cfg.n_action_steps
        return F.encode_action(np.eye(4), self.ep.T_world_cmd[idx], self.ep.gripper_cmd[idx], self.ep.progress[idx])


class ScriptedPolicy:
    """A sub-task's scripted demonstrator behind the policy interface (global frame):
    chains of scripted sub-policies test the chaining runtime without training.
    Its progress is 0 while the script runs and 1 once it has finished."""

    progress_threshold = 0.5

    def __init__(self, env: TeaEnv, task: str, seed: int = 0, n_obs: int = 3, horizon: int = 16,
                 n_action_steps: int = 1):  # the script is closed loop: re-read the world every step
        from acpl.policy import NO_SITES, PolicyConfig

        self.env, self.task, self.seed = env, task, seed
        self.cfg = PolicyConfig(frame="global", n_obs=n_obs, horizon=horizon, n_action_steps=n_action_steps,
                              **NO_SITES)
        self.script = None

    def predict(self, states: np.ndarray, seed: int | None = None) -> np.ndarray:
        from acpl.sim.demo import make_demonstrator

        if self.script is None:  # the script reads the world as it is when its turn comes
            demo = make_demonstrator(self.env.task, self.env.world, self.seed)
            self.script, self.last = demo.run(), (self.env.world.robot.tool_pose(), 0.0)
        T, g, prog = [], [], []
        for _ in range(self.cfg.horizon):
            step = next(self.script, None) if len(T) < self.cfg.n_action_steps else None
            if step is not None:
                self.last = step
            T.append(self.last[0])
            g.append(self.last[1])
            prog.append(0.0 if step is not None else 1.0)
        return F.encode_action(np.eye(4), np.array(T), np.array(g), np.array(prog))


class HoldPolicy:
    """Holds the tool where it is with a fixed gripper command and never makes progress."""

    progress_threshold = 0.9

    def __init__(self, env: TeaEnv, gripper: float, n_obs: int = 3, horizon: int = 16, n_action_steps: int = 8):
        from acpl.policy import NO_SITES, PolicyConfig

        self.env, self.gripper = env, gripper
        self.cfg = PolicyConfig(frame="global", n_obs=n_obs, horizon=horizon, n_action_steps=n_action_steps,
                              **NO_SITES)

    def predict(self, states: np.ndarray, seed: int | None = None) -> np.ndarray:
        T = np.repeat(self.env.world.robot.tool_pose()[None], self.cfg.horizon, axis=0)
        g = np.full(self.cfg.horizon, self.gripper)
        return F.encode_action(np.eye(4), T, g, np.zeros(self.cfg.horizon))
