"""Sub-tasks of the tea-serving benchmark: start states, success, failure.

Each sub-task names its affordance frame (a site), its tool frame (the grasp
site), the reference point its ``oriented-yaw`` frame faces, a time limit, the
start-state distribution of each split and a success predicate in world terms.

Splits (a seed makes every episode reproducible):

``train``  the object at one nominal place, rotated in place over the task's
           yaw range, a few mm of jitter; the tool at home with 1 cm jitter.
``ind``    the same distribution (other seeds).
``ood``    the object anywhere in the reachable table region at least
           ``OOD_MIN_DISTANCE`` from the nominal place, any yaw in the range;
           where a held object is involved its start relative to the placed
           object varies too.

Two more training sets for the Fig. 3 ablation (demonstrations, not evaluation):

``spread-fixed``  the object anywhere in the region (near the nominal place too),
                  always at one world yaw: the one that puts it at ``FIXED_QUANTILE``
                  of its yaw range at the nominal place;
``spread-any``    anywhere in the region, any yaw in the range.

Success may depend on what happened during the episode (a pour held for a
second, a full stirring revolution): ``track(world, memo)`` runs after every
10 Hz step with a dict that lives for one episode, and ``success(world, memo)``
reads it.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from acpl.errors import InputError
from acpl.geometry import make_pose, rot_z, yaw_of
from acpl.interface import CONTROL_PERIOD, GRIPPER_CLOSED
from acpl.outcome import Reason
from acpl.sim.objects import GRASP_SITES, TEA_SET
from acpl.sim.world import StartState, World

STEP_DT = CONTROL_PERIOD  # s, the rate at which commands are sent and track() is called

SPLITS = ("train", "ind", "ood", "spread-fixed", "spread-any")
#: The first evaluation episode's seed (episode i starts from seed EVAL_SEED + i); demonstrations use 0, 1, ...
EVAL_SEED = 1000
#: Where a ``spread-fixed`` start's yaw sits in its range at the nominal place.
FIXED_QUANTILE = 0.75
OOD_MIN_DISTANCE = 0.08  # m from the training place
#: Reachable table region used by ``ood`` placements (x, y bounds in m).
OOD_REGION = ((0.38, 0.62), (-0.25, 0.25))
TRAIN_JITTER = 0.004  # m
TOOL_JITTER = 0.01  # m
TOOL_HOME = np.array([0.35, 0.0, 0.25])
R_TOOL_DOWN = np.diag([1.0, -1.0, -1.0])  # tool z down, x forward


def facing_yaw(xy: np.ndarray) -> float:
    """World yaw of the direction from a table point towards the robot base."""
    return float(np.arctan2(-xy[1], -xy[0]))


def wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


def jittered_place(nominal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """An object's (x, y) (m) at its training place ``nominal``, within ``TRAIN_JITTER``."""
    return nominal + rng.uniform(-TRAIN_JITTER, TRAIN_JITTER, 2)


def ood_place(nominal: np.ndarray, rng: np.random.Generator, region=OOD_REGION,
              free: Callable[[np.ndarray], bool] | None = None, tries: int | None = None) -> np.ndarray | None:
    """An OOD (x, y) (m): drawn uniformly in ``region`` ((x0, x1), (y0, y1)) until it lies at
    least ``OOD_MIN_DISTANCE`` from the training place ``nominal`` and ``free(p)`` holds (a
    composition's other objects' footprints). None after ``tries`` draws (default: no limit).
    Every OOD start of a sub-task and of a composition is drawn here, in this order."""
    (x0, x1), (y0, y1) = region
    for _ in itertools.count() if tries is None else range(tries):
        p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
        if np.linalg.norm(p - nominal) >= OOD_MIN_DISTANCE and (free is None or free(p)):
            return p
    return None


def _place(split: str, nominal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}; choose one of {', '.join(SPLITS)}")
    if split in ("train", "ind"):
        return jittered_place(nominal, rng)
    if split.startswith("spread"):
        (x0, x1), (y0, y1) = OOD_REGION
        return np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
    return ood_place(nominal, rng)


def _yaw_in(low: float, high: float, rng: np.random.Generator, quantile: float | None = None) -> float:
    """A yaw (rad) in [low, high): drawn uniformly; or at ``quantile`` in [0, 1] of the range,
    where 1 gives ``high`` itself, the range's far end (``acpl.collect``'s ``ends`` spread)."""
    if quantile is None:
        return float(rng.uniform(low, high))
    if not 0.0 <= quantile <= 1.0:
        raise InputError(f"a start's quantile must be in [0, 1], got {quantile}")
    return float(low + quantile * (high - low))


def _start_yaw(split: str, xy: np.ndarray, nominal, low: float, high: float, rng: np.random.Generator,
               quantile: float | None = None, facing: bool = True) -> float:
    """A start's world yaw (rad): ``facing`` adds the direction from ``xy`` to the base to an
    offset in [low, high) drawn (or at ``quantile``); a ``spread-fixed`` start has the one
    yaw that ``FIXED_QUANTILE`` of the range gives at the ``nominal`` place."""
    if split == "spread-fixed":
        return (facing_yaw(np.asarray(nominal)) if facing else 0.0) + _yaw_in(low, high, rng, FIXED_QUANTILE)
    return (facing_yaw(xy) if facing else 0.0) + _yaw_in(low, high, rng, quantile)


def _tool_start(rng: np.random.Generator, yaw: float = 0.0) -> np.ndarray:
    return make_pose(rot_z(yaw) @ R_TOOL_DOWN, TOOL_HOME + rng.uniform(-TOOL_JITTER, TOOL_JITTER, 3))


#: How a sub-task's episode starts (demonstrations and evaluation alike):
#: ``approach``  the robot first moves from where it is to the sub-task's pre-pose
#:               in front of the object (see :func:`approach_pose`), so the tool
#:               starts the same in the object's facing frame wherever the object
#:               stands (acpl's default);
#: ``home``      the policy starts wherever the tool is (at home): the paper's setting.
START_MODES = ("approach", "home")


def check_start_mode(mode: str) -> str:
    if mode not in START_MODES:
        raise InputError(f"unknown start mode {mode!r}; choose one of {', '.join(START_MODES)}")
    return mode


#: The pre-pose: this far (m) from the object's origin on the table line towards the
#: robot base, at the home's height, the tool facing the object.
APPROACH_DISTANCE = 0.15


def approach_pose(p_world_obj: np.ndarray, offset: np.ndarray | None = None) -> np.ndarray:
    """The tool's pre-pose ``T_world_pre`` for a sub-task whose object stands at
    ``p_world_obj`` (robot base frame, m; only x and y are used).

    The tool stands ``APPROACH_DISTANCE`` from the object on the line from it to the
    base, at the height of ``TOOL_HOME``, pointing down with its x-axis along the
    line towards the object. Turning the object's place about the base turns the
    pre-pose with it, so the tool starts the same relative to the object, seen from
    a frame that faces the base, wherever the object stands. ``offset`` (3,) is
    added to the position: the episode's 1 cm home jitter, for variety.
    """
    c = np.asarray(p_world_obj, float)[:2]
    yaw = facing_yaw(c)
    p = np.array([c[0] + APPROACH_DISTANCE * np.cos(yaw), c[1] + APPROACH_DISTANCE * np.sin(yaw), TOOL_HOME[2]])
    return make_pose(rot_z(yaw + np.pi) @ R_TOOL_DOWN, p + (0.0 if offset is None else offset))


@dataclass(frozen=True)
class SubTask:
    """One sub-task. ``obj`` is the object the task is about (the one placed at
    ``nominal`` in training); ``objects`` are all bodies its world needs."""

    name: str
    afford: str  # affordance site
    reference: str  # what the oriented-yaw frame faces: "base" or a body name
    time_limit: float  # s
    nominal: tuple[float, float]  # training place of ``obj`` (m)
    obj: str
    objects: tuple[str, ...]
    held: str | None = None  # the object in the gripper at the start
    upright: tuple[str, ...] = field(default=())  # objects that must not tip over
    #: whether the task moves its affordance's object (perception must then keep seeing it;
    #: a static target's last pose stands while the robot's own arm occludes it)
    afford_moves: bool = False
    #: the affordance is round about its z-axis (a rim, a saucer, a coaster), so its turn
    #: carries nothing a policy needs (``PolicyConfig.round_afford``, :func:`acpl.frames.untwisted`)
    afford_round: bool = False
    #: the affordance rides in the gripper once grasped (a spoon's handle), so a frame built on its
    #: current pose rises with the hand and hides the lift (``PolicyConfig.hold_frame``)
    afford_grasped: bool = False
    #: the sub-task is the same seen in a mirror through the vertical plane from its object towards
    #: the robot (a handle turned +a or -a from facing it), so a policy in a mirror frame also learns
    #: each demonstration reflected (``PolicyConfig.mirror``). Declared where it measured better:
    #: the teapot's push (docs/generalisation, session 35); the cup's push, as symmetric, lost 2 + 2 of
    #: 60 + 60 with it (its mirrored pushes tip the cup at large turns) and does not declare it
    mirror_symmetric: bool = False
    #: how a grasping sub-policy hands this sub-task its held object, which its demonstrations then
    #: cover (``acpl collect``'s default): the grasp turned about the fingers' axis over ``held_turn``
    #: (degrees, ``StartState.held_turn``), tilted about the tool's x-axis over ``held_tilt`` (degrees,
    #: ``StartState.held_tilt``) and shifted towards the fingertips over ``held_depth`` (mm,
    #: ``StartState.held_depth``). None: the one canonical grasp the simulator puts in the hand
    held_turn: tuple[float, float] | None = None
    held_tilt: tuple[float, float] | None = None
    held_depth: tuple[float, float] | None = None
    #: a site on the held object whose pose the state shows beside the hand's, so that a grasp that
    #: turned or slid is seen (``PolicyConfig.held_site``'s ``"declared"``). None: none shown
    held_site: str | None = None
    #: a site on the held object that is the sub-task's tool: the state shows it and the actions
    #: target it in place of the grasp point, reached through the grasp as seen
    #: (``PolicyConfig.tool_site``'s ``"declared"``). None: the grasp point, the paper's
    tool_site: str | None = None

    def sample_start(self, split: str, rng: np.random.Generator, quantile: float | None = None) -> StartState:
        """Default for a task that starts holding something: ``obj`` on the table at
        its split's place with any yaw, ``held`` in the gripper at the tool's start.

        ``quantile`` in [0, 1] (every task's ``sample_start`` takes it) puts the start's
        yaw at that point of its range instead of drawing it: demonstrations spread
        evenly over the range (``acpl.collect.SPREADS``)."""
        if self.held is None:
            raise NotImplementedError(f"{self.name} must define its start states")
        xy = _place(split, np.array(self.nominal), rng)
        tool, home = self._held_tool_start(split, rng)
        yaw = _start_yaw(split, xy, self.nominal, -np.pi, np.pi, rng, quantile, facing=False)
        return StartState(tool, 1.0, {self.obj: (xy[0], xy[1], yaw)}, held=self.held, meta={"T_world_home": home})

    def success(self, world: World, memo: dict | None = None) -> bool:
        raise NotImplementedError

    def track(self, world: World, memo: dict) -> None:
        """Update the episode's memory after a step (default: nothing to remember)."""

    def failure(self, world: World) -> Reason | None:
        """Why the episode ends early (an object tipped, a held one dropped), or None."""
        for name in self.upright:
            if world.tilt(name) > TIP_ANGLE or world.object_pose(name)[2, 3] < -0.02:
                return Reason.TIPPED
        if self.held is not None and self.held_dropped(world):
            return Reason.DROPPED
        return None

    def held_dropped(self, world: World) -> bool:
        """The held object's grasp point is far from the tool and it rests low: it fell."""
        gap = np.linalg.norm(world.site(GRASP_SITES[self.held])[:3, 3] - world.robot.tool_pose()[:3, 3])
        return bool(gap > DROP_DISTANCE and not world.touching(self.held, "panda0_"))

    def reference_point(self, world: World) -> np.ndarray:
        """World point the ``oriented-yaw`` frame faces at the episode's start."""
        if self.reference == "base":
            return np.zeros(3)
        return world.object_pose(self.reference)[:3, 3]

    def _held_tool_start(self, split: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(the tool's start, its home): apart at ``ood``, where the held object's start
        relative to the placed one varies too (the approach, if any, absorbs it)."""
        home = _tool_start(rng)
        tool = home.copy()
        if split == "ood":
            tool[:2, 3] += rng.uniform(-0.05, 0.05, 2)
        return tool, home


TIP_ANGLE = np.deg2rad(60.0)  # an object tilted further has fallen over
DROP_DISTANCE = 0.05  # m between the tool and a held object's grasp point


def held_by_gripper(world: World, name: str) -> bool:
    return world.robot.gripper_state() > GRIPPER_CLOSED and world.touching(name, "panda0_")


def released(world: World, name: str) -> bool:
    return world.robot.gripper_state() < GRIPPER_CLOSED and not world.touching(name, "panda0_")


class RotateGrasp(SubTask):
    """Push an object's handle round until it faces the robot, then grasp it and lift.

    Start: the handle turned by up to ``YAW_RANGE`` from facing the robot, the
    tool at home. Success: the object is held by its handle 2 cm or more above
    the table, the handle within ``FACING_TOL`` of facing the robot, the object
    tilted less than 25 degrees.
    """

    YAW_RANGE = np.deg2rad(90.0)
    FACING_TOL = np.deg2rad(20.0)
    LIFT = 0.02

    def sample_start(self, split, rng, quantile=None):
        xy = _place(split, np.array(self.nominal), rng)
        yaw = _start_yaw(split, xy, self.nominal, -self.YAW_RANGE, self.YAW_RANGE, rng, quantile)
        return StartState(_tool_start(rng), 0.0, {self.obj: (xy[0], xy[1], yaw)})

    def handle_error(self, world: World) -> float:
        """Signed angle (rad) from the direction facing the robot to the handle's direction."""
        T = world.object_pose(self.obj)
        return wrap(yaw_of(T[:3, :3]) - facing_yaw(T[:2, 3]))

    def success(self, world, memo=None):
        return bool(
            world.object_pose(self.obj)[2, 3] > self.LIFT
            and abs(self.handle_error(world)) < self.FACING_TOL
            and world.tilt(self.obj) < np.deg2rad(25)
            and held_by_gripper(world, self.obj)
        )


class PlaceHeld(SubTask):
    """Carry the held object over ``obj`` (a saucer, a coaster), lower it and let go.

    Start: the object grasped by its handle at the tool's home pose; ``obj`` on
    the table. Success: the held object rests upright (tilt < 15 degrees) on
    ``obj``, its centre within ``CENTRE_TOL`` of the affordance site, released
    (gripper open, no finger contact).
    """

    CENTRE_TOL = 0.025

    def success(self, world, memo=None):
        held, target = world.object_pose(self.held), world.site(self.afford)
        return bool(
            np.linalg.norm(held[:2, 3] - target[:2, 3]) < self.CENTRE_TOL
            and abs(held[2, 3] - target[2, 3]) < 0.012
            and world.tilt(self.held) < np.deg2rad(15)
            and released(world, self.held)
        )

    def failure(self, world):
        if world.object_pose(self.held)[2, 3] < -0.01 or world.tilt(self.held) > TIP_ANGLE:
            return Reason.TIPPED
        return None


class PourTea(SubTask):
    """Hold the teapot's spout tip over the cup's opening, tilted, for a second.

    Start: the teapot held by its handle at the tool's home pose; the cup on the
    table. Pouring is judged geometrically (no fluid): the spout tip within
    ``TIP_TOL`` of the rim centre horizontally and 0 to ``TIP_HEIGHT`` above it,
    the teapot tilted ``POUR_TILT`` or more, for ``POUR_TIME`` without a break.
    Success: that pour happened, the teapot is upright again (tilt < 20 degrees)
    and still held.
    """

    TIP_TOL = 0.025
    TIP_HEIGHT = 0.08
    POUR_TILT = np.deg2rad(30.0)
    POUR_TIME = 1.0

    def pouring(self, world: World) -> bool:
        tip, rim = world.site("teapot/spout")[:3, 3], world.site("cup/rim")[:3, 3]
        dz = tip[2] - rim[2]
        return bool(
            np.linalg.norm(tip[:2] - rim[:2]) < self.TIP_TOL
            and 0.0 < dz < self.TIP_HEIGHT
            and world.tilt("teapot") >= self.POUR_TILT
        )

    def track(self, world, memo):
        memo["pour_time"] = memo.get("pour_time", 0.0) + STEP_DT if self.pouring(world) else 0.0
        if memo["pour_time"] >= self.POUR_TIME - 1e-9:
            memo["poured"] = True

    def success(self, world, memo=None):
        return bool(
            (memo or {}).get("poured", False)
            and world.tilt("teapot") < np.deg2rad(20)
            and held_by_gripper(world, "teapot")
        )


def spoon_in_basin(xy: np.ndarray, yaw: float) -> np.ndarray:
    """``T_world_spoon`` for the spoon standing in a basin at ``xy``: bowl on the floor,
    handle along ``yaw`` resting on the rim (the world settles it at reset)."""
    return make_pose(rot_z(yaw), [xy[0], xy[1], TEA_SET["basin"].wall])


class PickSpoon(SubTask):
    """Lift the teaspoon out of the sugar basin by its handle without tipping its bowl.

    Start: the basin on the table, the spoon in it (bowl on the floor, handle on
    the rim) with the handle turned up to ``YAW_RANGE`` from pointing at the
    robot; the tool at home. Success: the spoon is held, its bowl ``CLEAR`` or
    more above the basin's rim and tilted less than ``BOWL_TILT``. A bowl tilted
    past ``SPILL_TILT`` spills the sugar: failure.
    """

    YAW_RANGE = np.deg2rad(60.0)
    CLEAR = 0.03
    BOWL_TILT = np.deg2rad(20.0)
    SPILL_TILT = np.deg2rad(45.0)

    def sample_start(self, split, rng, quantile=None):
        xy = _place(split, np.array(self.nominal), rng)
        yaw = _start_yaw(split, xy, self.nominal, -self.YAW_RANGE, self.YAW_RANGE, rng, quantile)
        return StartState(_tool_start(rng), 0.0, {"basin": (xy[0], xy[1], 0.0)}, poses={"spoon": spoon_in_basin(xy, yaw)})

    def success(self, world, memo=None):
        bowl, rim = world.site("spoon/bowl")[:3, 3], world.site("basin/centre")[:3, 3]
        return bool(bowl[2] > rim[2] + self.CLEAR and world.tilt("spoon") < self.BOWL_TILT and held_by_gripper(world, "spoon"))

    def failure(self, world):
        if world.tilt("spoon") > self.SPILL_TILT:
            return Reason.SPILT
        if world.tilt("basin") > TIP_ANGLE:
            return Reason.TIPPED
        return None


class StirSpoon(SubTask):
    """Stir: the held spoon's bowl inside the cup, one full revolution about its axis.

    Start: the spoon held by its handle at the tool's home pose; the cup on the
    table. The bowl counts as inside while it is below the rim and within the
    cup's inner radius; the angle it turns about the cup's axis while inside is
    summed (only while the bowl is ``MIN_RADIUS`` or more off the axis, where
    its angle is well defined). The sum is a stir's only while it goes one way at
    a stir's pace: a step that turns the bowl more than ``MAX_STEP``, or a sum
    that falls back more than ``MAX_BACK`` from the furthest it reached in its
    sense (or changes sense), starts the count again. Success: ``REVOLUTION`` or
    more counted at some moment of the episode, and now the cup tilted less than
    15 degrees, the spoon still held.

    Until session 39 every step's change counted, wrapped to [-pi, pi]: a bowl
    jumping about inside the cup summed a revolution as a random walk, and a
    policy trained for 3 steps on a tiny network (its actions draws from the
    demonstrations' range) met the predicate on 6 of 50 OOD starts; under this
    count on none of them, while trained policies stir as before
    (docs/generalisation, sessions 39-40).
    """

    REVOLUTION = 2 * np.pi
    MIN_RADIUS = 0.005
    #: rad in one 10 Hz step: more is a jump, not a stir (the demonstrator turns 0.13-0.26 rad a step)
    MAX_STEP = 1.0
    #: rad the count may fall back from the furthest it reached before it starts again
    MAX_BACK = 0.5

    def bowl_in_cup(self, world: World) -> np.ndarray | None:
        """The bowl's offset from the cup's axis (x, y in m) while inside, else None."""
        cup = world.objects["cup"]
        bowl, rim = world.site("spoon/bowl")[:3, 3], world.site("cup/rim")[:3, 3]
        d = bowl[:2] - rim[:2]
        inside = np.linalg.norm(d) < cup.radius - cup.wall and bowl[2] < rim[2]
        return d if inside else None

    def track(self, world, memo):
        d = self.bowl_in_cup(world)
        if d is None or np.linalg.norm(d) < self.MIN_RADIUS:
            memo["last_angle"] = None
            return
        a = float(np.arctan2(d[1], d[0]))
        if memo.get("last_angle") is not None:
            step = wrap(a - memo["last_angle"])
            turned, furthest = memo.get("turned", 0.0) + step, memo.get("furthest", 0.0)
            if abs(step) > self.MAX_STEP or abs(furthest) - abs(turned) > self.MAX_BACK \
                    or (furthest and np.sign(turned) != np.sign(furthest)):
                turned = furthest = 0.0  # a jump, or turning back: not a stir's motion
            elif abs(turned) > abs(furthest):
                furthest = turned
            memo["turned"], memo["furthest"] = turned, furthest
        memo["last_angle"] = a
        if abs(memo.get("turned", 0.0)) >= self.REVOLUTION:
            memo["stirred"] = True

    def success(self, world, memo=None):
        return bool(
            (memo or {}).get("stirred", False)
            and world.tilt("cup") < np.deg2rad(15)
            and held_by_gripper(world, "spoon")
        )


#: The training place (x, y in m) of each object: one table layout for all
#: sub-tasks, so that a composition (Fig. 5) can start with every object at the
#: place its sub-policies were trained on. The cup is poured into and stirred
#: where ``place-cup-on-saucer`` leaves it: on the saucer.
TABLE_LAYOUT = {
    "cup": (0.45, 0.05),
    "saucer": (0.45, 0.22),
    "teapot": (0.62, -0.08),
    "coaster": (0.6, -0.24),
    "basin": (0.42, -0.2),
}

TASKS: dict[str, SubTask] = {
    t.name: t
    for t in (
        RotateGrasp("rotate-grasp-cup", "cup/handle", "base", 30.0, TABLE_LAYOUT["cup"], "cup", ("cup",), upright=("cup",),
                    afford_moves=True),
        PlaceHeld("place-cup-on-saucer", "saucer/centre", "cup", 20.0, TABLE_LAYOUT["saucer"], "saucer", ("cup", "saucer"), held="cup",
                  afford_round=True),
        RotateGrasp("rotate-grasp-teapot", "teapot/handle", "base", 30.0, TABLE_LAYOUT["teapot"], "teapot", ("teapot",),
                    upright=("teapot",), afford_moves=True, mirror_symmetric=True),
        # the grasps the teapot's push hands over (docs/chains, session 20: 2-14 mm shallower than the
        # canonical grasp, turned with it), with the spout as the pour's tool: measured as the study's
        # grasp2-spout (docs/generalisation, session 37; until then the spout was shown beside the hand,
        # default-grasp2)
        PourTea("pour-tea", "cup/rim", "teapot", 25.0, TABLE_LAYOUT["saucer"], "cup", ("teapot", "cup"), held="teapot",
                upright=("cup",), afford_round=True, held_turn=(-4.0, 8.0), held_depth=(0.0, 15.0),
                tool_site="teapot/spout"),
        PlaceHeld("place-teapot", "coaster/centre", "teapot", 20.0, TABLE_LAYOUT["coaster"], "coaster", ("teapot", "coaster"),
                  held="teapot", afford_round=True),
        PickSpoon("pick-spoon", "spoon/handle", "base", 15.0, TABLE_LAYOUT["basin"], "basin", ("basin", "spoon"),
                  upright=("basin",), afford_moves=True, afford_grasped=True),
        # the grasps the spoon's pick hands over (docs/chains, session 21: tilted -13 to 22 deg about the
        # tool's x-axis, 1-21 mm shallower), with the bowl as the stir's tool: measured as the study's
        # stir-bowl (docs/beyond-placement, session 40; until then the bowl was shown beside the hand,
        # default-stir-grasp)
        StirSpoon("stir-spoon", "cup/rim", "spoon", 25.0, TABLE_LAYOUT["saucer"], "cup", ("cup", "spoon"), held="spoon",
                  upright=("cup",), afford_round=True, held_tilt=(-8.0, 20.0), held_depth=(0.0, 15.0),
                  held_site="spoon/bowl", tool_site="spoon/bowl"),
    )
}


def get_task(name: str) -> SubTask:
    if name not in TASKS:
        raise InputError(f"unknown task {name!r}; available: {', '.join(TASKS)}")
    return TASKS[name]
