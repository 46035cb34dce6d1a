"""Scripted demonstrators: the demonstrations a teleoperator would give.

Each demonstrator is a generator that reads the world (closed loop) and yields
``(T_world_target, gripper)`` at the recording rate (10 Hz). Waypoints are
planned in the task's affordance frame, so the same script serves every
placement. Human-like variation per episode: speed (x0.8 to x1.25), small
waypoint offsets (a few mm), pauses.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from acpl.errors import InputError
from acpl.geometry import invert_pose, make_pose, rot_z, rotation_angle, step_towards, yaw_of
from acpl.sim.objects import GRASP_SITES
from acpl.sim.tasks import R_TOOL_DOWN, STEP_DT, PourTea, RotateGrasp, SubTask, wrap
from acpl.sim.world import R_OBJ_TOOL, World

Target = tuple[np.ndarray, float]


def vertical_tool(T_world_tool: np.ndarray, z: float | None = None) -> np.ndarray:
    """The pose with the same heading but the tool exactly vertical (z down), optionally at height ``z``."""
    yaw = yaw_of(T_world_tool[:3, :3])
    out = make_pose(rot_z(yaw) @ R_TOOL_DOWN, T_world_tool[:3, 3])
    if z is not None:
        out[2, 3] = z
    return out


class Demonstrator:
    def __init__(self, task: SubTask, world: World, rng: np.random.Generator):
        self.task, self.world, self.rng = task, world, rng
        self.speed = 0.07 * rng.uniform(0.8, 1.25)  # m/s
        self.turn = np.deg2rad(45) * rng.uniform(0.8, 1.25)  # rad/s
        self.cmd = world.robot.tool_pose()  # last commanded target

    def move(self, goal: Callable[[], np.ndarray] | np.ndarray, gripper: float, tol: float = 0.004,
             timeout: float = 10.0, settle: float | None = None) -> Iterator[Target]:
        """Go to ``goal`` (a pose, or a function giving it, re-read each step); done when
        the command has reached it in position and rotation and the tool is within ``tol``,
        or, with ``settle`` (s), that long after the command reached it whatever the tool's
        error (a tool held off its goal by contact does not wait out ``timeout``)."""
        arrived = 0
        for _ in range(int(timeout / STEP_DT)):
            T_goal = goal() if callable(goal) else goal
            self.cmd = step_towards(self.cmd, T_goal, self.speed * STEP_DT, self.turn * STEP_DT)
            yield self.cmd, gripper
            err = np.linalg.norm(self.world.robot.tool_pose()[:3, 3] - T_goal[:3, 3])
            turned = rotation_angle(self.cmd[:3, :3].T @ T_goal[:3, :3]) < 1e-3
            there = np.linalg.norm(self.cmd[:3, 3] - T_goal[:3, 3]) < 1e-6 and turned
            arrived = arrived + 1 if there else 0
            if there and (err < tol or (settle is not None and arrived * STEP_DT >= settle)):
                return

    def hold(self, gripper: float, seconds: float) -> Iterator[Target]:
        for _ in range(int(round(seconds / STEP_DT))):
            yield self.cmd, gripper

    def lift(self, dz: float, gripper: float, tol: float = 0.008) -> Iterator[Target]:
        up = self.cmd.copy()
        up[2, 3] += dz
        yield from self.move(up, gripper, tol=tol)

    def offset(self, scale: float = 0.003) -> np.ndarray:
        return self.rng.uniform(-scale, scale, 3)

    def T_tool_held(self, name: str) -> np.ndarray:
        """The held object's pose in the tool frame, as it sits in the fingers now."""
        return invert_pose(self.world.robot.tool_pose()) @ self.world.object_pose(name)

    def grasp_pose(self, name: str, dz: float = 0.0) -> np.ndarray:
        """Vertical tool pose grasping ``name`` by its handle, ``dz`` above the grasp point."""
        T = self.world.site(GRASP_SITES[name]) @ make_pose(R_OBJ_TOOL, np.zeros(3))
        return vertical_tool(T, T[2, 3] + dz)

    def run(self) -> Iterator[Target]:
        raise NotImplementedError


class RotateGraspDemo(Demonstrator):
    """Push the handle round with the closed gripper along an arc about the object's
    current centre until it faces the robot, then grasp the handle bar and lift.

    The closed gripper pushes the same whichever way it faces, so for the push
    the hand takes the one of its two headings (x at the axis or away from it)
    that keeps the wrist furthest from its limits over the whole arc.
    """

    DONE_TOL = np.deg2rad(6.0)
    GOOD_ENOUGH = np.deg2rad(12.0)  # stop a push that has stalled this close (success allows 20)
    RETREAT = 0.25  # rad along the arc, away from the handle, before the hand rises (docs/generalisation)
    #: s the hand stays where the push left it before it backs away (0: it backs away at once, the default;
    #: docs/generalisation, session 25: at 0.8 s the teapot's push lost 12 points at OOD, paired, and still overshot)
    DWELL = 0.0
    flip = 0.0

    def tool_at(self, angle: float, radius: float, z: float) -> np.ndarray:
        """Tool pose at ``angle`` about the object's centre, x pointing at its axis (or away, if flipped)."""
        c = self.world.object_pose(self.task.obj)[:3, 3]
        p = c + np.array([radius * np.cos(angle), radius * np.sin(angle), 0.0])
        p[2] = z
        return make_pose(rot_z(angle + np.pi + self.flip) @ R_TOOL_DOWN, p)

    def choose_flip(self, a_from: float, a_to: float) -> float:
        """0 or pi: the heading offset whose largest tool yaw over the arc is smallest."""
        arc = a_from + np.linspace(0.0, 1.0, 9) * wrap(a_to - a_from)
        worst = [np.max(np.abs([wrap(a + np.pi + f) for a in arc])) for f in (0.0, np.pi)]
        return float(np.pi * int(np.argmin(worst)))

    def handle_angle(self) -> float:
        T = self.world.object_pose(self.task.obj)
        return float(yaw_of(T[:3, :3]))

    def run(self):
        task: RotateGrasp = self.task  # type: ignore[assignment]
        obj = self.world.objects[task.obj]
        handle_z = obj.handle_centre[2]
        push_z, grasp_z = handle_z + 0.01, handle_z + 0.003  # pads cover the handle
        safe_z = max(0.13, obj.top + 0.06)  # the fingers reach 3 cm below the tool point
        r_push = obj.radius + obj.handle_reach * 0.7
        beta = (obj.handle_thickness + 0.02) / r_push  # clearance beside the handle
        e = task.handle_error(self.world)
        if abs(e) > self.DONE_TOL:
            s = np.sign(e)
            a0 = self.handle_angle() + s * (beta + 0.25)
            self.flip = self.choose_flip(a0, a0 - e)
            start = lambda: self.tool_at(self.handle_angle() + s * (beta + 0.25), r_push, safe_z)
            yield from self.move(start, 1.0, tol=0.01)
            down = lambda: self.tool_at(self.handle_angle() + s * (beta + 0.25), r_push, push_z)
            yield from self.move(down, 1.0, tol=0.006)
            history = []
            for _ in range(int(20 / STEP_DT)):
                e = task.handle_error(self.world)
                history.append(abs(e))
                stalled = len(history) > 10 and history[-11] - abs(e) < np.deg2rad(0.5)
                if abs(e) < self.DONE_TOL or (stalled and abs(e) < self.GOOD_ENOUGH):
                    break
                lead = min(0.25, abs(e)) * 0.6
                goal = self.tool_at(self.handle_angle() + s * (beta - lead), r_push, push_z)
                self.cmd = step_towards(self.cmd, goal, self.speed * STEP_DT, self.turn * STEP_DT)
                yield self.cmd, 1.0
            if self.DWELL > 0:  # stop where the tool is (the command leads it), and stay
                self.cmd = self.world.robot.tool_pose()
                yield from self.hold(1.0, self.DWELL)
            # Back away from the handle along the arc and outwards while rising, so that no
            # blend of the push's end with what follows sweeps the tool through the handle.
            away = lambda: self.tool_at(self.handle_angle() + s * (beta + self.RETREAT), r_push + 0.02, safe_z)
            yield from self.move(away, 1.0, tol=0.01)
            up = self.cmd
            if self.flip:  # turn back through yaw 0, away from the wrist's limits
                yaw = yaw_of(up[:3, :3])
                back = yaw - np.pi if yaw > 0 else yaw + np.pi
                mid = make_pose(rot_z(0.5 * (yaw + back)) @ R_TOOL_DOWN, up[:3, 3])
                yield from self.move(mid, 1.0, tol=0.01)
                self.flip = 0.0
        # Grasp: above the handle bar, fingers open, then down, close, lift.
        dz = grasp_z - handle_z
        yield from self.move(lambda: self.grasp_pose(task.obj, safe_z - handle_z), 0.0, tol=0.006)
        yield from self.move(lambda: self.grasp_pose(task.obj, dz), 0.0, tol=0.004)
        yield from self.hold(1.0, 0.8 * self.rng.uniform(0.8, 1.2))
        yield from self.lift(0.05, 1.0)
        yield from self.hold(1.0, 0.5)


class PlaceHeldDemo(Demonstrator):
    """Carry the held object above the target site, lower it onto it, release, retreat."""

    def held_over(self, height: float) -> np.ndarray:
        """Tool pose that puts the held object's base ``height`` above the target site.

        Planned in the target's frame: the object's offset from the tool is the one it
        has in the gripper now, so an object that slipped a little still lands centred.
        """
        p_obj_in_tool = self.T_tool_held(self.task.held)[:3, 3]
        centre = self.world.site(self.task.afford)[:3, 3]
        R = vertical_tool(self.world.robot.tool_pose())[:3, :3]
        return make_pose(R, centre + np.array([0, 0, height]) - R @ p_obj_in_tool + self.aim)

    def run(self):
        self.aim = np.append(self.offset(0.003)[:2], 0.0)
        yield from self.move(self.held_over(0.06), 1.0, tol=0.008)
        yield from self.move(self.held_over(0.006), 1.0, tol=0.004)
        yield from self.hold(1.0, 0.3)
        yield from self.hold(0.0, 0.8 * self.rng.uniform(0.8, 1.2))
        back = self.cmd.copy()
        back[:3, 3] -= 0.04 * back[:3, 0]  # back out along the handle, then up
        yield from self.move(back, 0.0, tol=0.01)
        yield from self.lift(0.06, 0.0, tol=0.01)


class PourTeaDemo(Demonstrator):
    """Bring the spout tip above the cup's rim, tilt the teapot about the tip, pour while
    tilting back and rising, tilt back, withdraw to one side.

    The hand pours from the side of the cup nearest a comfortable working point
    15 cm in front of where it starts, so a cup close to the robot is poured
    into from the side instead of from a folded-up arm.

    No pose is passed twice with different continuations, and the hand rests only at
    the end, at a place it never passed before: a policy sees the last few poses, so a
    pose that leads on in two ways is one it may stop at. Policies trained on a still
    pour kept pouring until the time ran out; trained on a pour that tilted on from a
    random peak, they tilted on past every demonstration. The teapot tilts to
    ``PEAK_TILT`` (the same in every demonstration) and pours while tilting back to
    ``POUR_END_TILT`` and rising ``POUR_RISE``, so the way back is not the way up; it tilts
    back to ``STOP_TILT`` over the cup, then upright while drawing back ``WITHDRAW``, so
    the teapot is level again only far from the line it came down. A demonstration that
    ended rising above the cup on that line left policies hovering there, 7 cm above the
    rim; one that tilted upright over the cup and then withdrew left them withdrawing
    before they had poured (docs/generalisation).
    """

    PEAK_TILT = np.deg2rad(50.0)
    POUR_END_TILT = np.deg2rad(32.0)  # still past PourTea.POUR_TILT (30 deg)
    POUR_HEIGHT = 0.05  # m, spout tip above the rim (plus aim) while tilting up
    POUR_RISE = 0.03  # m, the tip rises this much while pouring (PourTea.TIP_HEIGHT is 8 cm)
    STOP_TILT = np.deg2rad(20.0)  # below it the pour has stopped; the hand draws back from here
    WITHDRAW = 0.10  # m, horizontal, away from the cup, covered while tilting upright from STOP_TILT
    SETTLE = 1.0  # s the hand waits above the rim for the teapot to come down before it tilts

    def tool_for(self, tilt: float, height: float, back: float = 0.0) -> np.ndarray:
        """Tool pose that puts the spout tip ``height`` above the rim centre, ``back``
        (m) from it horizontally towards the hand, with the teapot tilted by ``tilt``
        (rad, spout down)."""
        rim = self.world.site("cup/rim")[:3, 3]
        # Teapot +x (its handle) points back at the hand; tilting about its y lowers the spout.
        c, s = np.cos(-tilt), np.sin(-tilt)
        R_world_teapot = rot_z(self.heading + np.pi) @ np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
        tip = self.world.objects["teapot"].spout_tip
        towards_hand = -np.array([np.cos(self.heading), np.sin(self.heading), 0.0])
        p = rim + np.array([0.0, 0.0, height]) + self.aim + back * towards_hand - R_world_teapot @ tip
        return make_pose(R_world_teapot, p) @ self.T_held_tool

    def run(self):
        task: PourTea = self.task  # type: ignore[assignment]
        self.aim = np.append(self.offset(0.004)[:2], 0.0)
        self.T_held_tool = invert_pose(self.T_tool_held("teapot"))
        comfort = self.world.robot.tool_pose()[:2, 3] + np.array([0.15, 0.0])
        d = self.world.site("cup/rim")[:2, 3] - comfort
        self.heading = float(np.arctan2(d[1], d[0])) if np.linalg.norm(d) > 1e-3 else 0.0
        self.turn *= 0.5  # a full teapot swings in the fingers if turned fast
        yield from self.move(lambda: self.tool_for(0.0, 0.1), 1.0, tol=0.008)
        h0, h1 = self.POUR_HEIGHT, self.POUR_HEIGHT + self.POUR_RISE
        # With the cup's handle under the teapot the descent stops short on it: pour from there
        # after SETTLE instead of resting on the handle until the move times out (docs/generalisation).
        yield from self.move(lambda: self.tool_for(0.0, h0), 1.0, tol=0.005, settle=self.SETTLE)
        if self.POUR_END_TILT <= task.POUR_TILT:
            raise InputError("the pour must end tilted past the task's pouring tilt")
        rate = self.turn * 0.6  # the hand swings about the spout tip: turn slowly
        for tilt in np.append(np.arange(rate * STEP_DT, self.PEAK_TILT, rate * STEP_DT), self.PEAK_TILT):
            self.cmd = self.tool_for(tilt, h0)
            yield self.cmd, 1.0
        pour_steps = int(round((task.POUR_TIME + 1.0 * self.rng.uniform(0.8, 1.2)) / STEP_DT))
        sweep = self.PEAK_TILT - self.POUR_END_TILT
        for f in np.arange(1, pour_steps + 1) / pour_steps:
            self.cmd = self.tool_for(self.PEAK_TILT - sweep * f, h0 + (h1 - h0) * f)
            yield self.cmd, 1.0
        for tilt in np.arange(self.POUR_END_TILT, self.STOP_TILT, -rate * STEP_DT):  # the flow stops
            self.cmd = self.tool_for(tilt, h1)
            yield self.cmd, 1.0
        untilt = np.arange(self.STOP_TILT, 0.0, -rate * STEP_DT)
        for k, tilt in enumerate(untilt, 1):  # upright while drawing back: never down the way it came
            self.cmd = self.tool_for(tilt, h1, back=self.WITHDRAW * k / len(untilt))
            yield self.cmd, 1.0
        yield from self.move(lambda: self.tool_for(0.0, h1, back=self.WITHDRAW), 1.0, tol=0.008)
        yield from self.hold(1.0, 0.5)


class PickSpoonDemo(Demonstrator):
    """Open above the spoon's handle, go down, the last ``SLOW_HEIGHT`` slowly, close while
    creeping up ``CREEP``, lift the spoon straight out, slowly.

    At full speed the tool covers 3-8 mm a step as it reaches the handle, so a policy that
    closes one or two steps early (its chunks run open loop) closes 1-2 cm above the grasp
    and the spoon pivots in the fingers (docs/generalisation); the slow end makes a step
    early cost millimetres."""

    SLOW_HEIGHT = 0.02  # m above the grasp
    SLOW = 0.35  # of the demonstration's speed over the last SLOW_HEIGHT
    CREEP = 0.01  # m the hand rises at that speed while the fingers close

    def run(self):
        yield from self.move(lambda: self.grasp_pose("spoon", 0.08), 0.0, tol=0.006)
        yield from self.move(lambda: self.grasp_pose("spoon", self.SLOW_HEIGHT), 0.0, tol=self.SLOW_HEIGHT)
        speed, self.speed = self.speed, self.speed * self.SLOW
        yield from self.move(lambda: self.grasp_pose("spoon", 0.002), 0.0, tol=0.004)
        # close while creeping up (no rest with the fingers closing: a still pose that leads
        # on in two ways is one a policy may stop at), then lift
        yield from self.lift(self.CREEP, 1.0, tol=0.004)
        self.speed = speed * 0.7  # a spoon full of sugar comes out gently
        yield from self.lift(0.13 - self.CREEP, 1.0)
        yield from self.hold(1.0, 0.5)


class StirSpoonDemo(Demonstrator):
    """Lower the bowl into the cup, spiral it outwards about the cup's axis 1.3 times,
    lift it out.

    One way of stirring, the same in the cup's frame facing the robot: the spiral starts
    on the side nearest the robot (a few degrees of variation) and turns counter-clockwise
    seen from above. A demonstrator that picked the direction and the starting angle at
    random gave ten demonstrations of several motions from one state, which the policy
    averaged into a circle of 2-6 mm that never counted a revolution. A circle of 1.3
    turns passes its first 0.3 turn twice, and a policy that sees the last few poses
    cannot tell the passes apart (stir-spoon policies circled at 6 mm, near the 5 mm the
    task counts from, and timed out); on a spiral the radius says how far the stir has
    gone. Policies trained on an 8-16 mm spiral still stirred at 7 mm (median), so the
    spiral runs 12-20 mm.

    It still ends at rest 4 cm above the cup, where it passed on the way in. Endings that
    rest elsewhere were measured and are worse (docs/generalisation, "Demonstrations that
    rest only at the end"): the policies then lift out and withdraw before 2 pi has turned."""

    RADIUS_START, RADIUS_END = 0.012, 0.020  # m, the spiral's radius about the cup's axis (the task counts from 5 mm)

    def tool_for(self, angle: float | None, height: float, radius: float = 0.0) -> np.ndarray:
        """Tool pose that puts the bowl ``height`` above the cup's floor, ``radius`` off
        the cup's axis at ``angle`` (None: on the axis); the handle points back at the robot."""
        cup = self.world.objects["cup"]
        rim = self.world.site("cup/rim")[:3, 3]
        heading = np.arctan2(rim[1], rim[0])
        R = rot_z(heading) @ R_TOOL_DOWN
        p_bowl = rim + np.array([0.0, 0.0, height + cup.wall - cup.height])
        p_bowl[:2] += self.bias
        if angle is not None:
            p_bowl[:2] += radius * np.array([np.cos(angle), np.sin(angle)])
        return make_pose(R, p_bowl - R @ self.p_bowl_in_tool)

    def run(self):
        T_world_tool = self.world.robot.tool_pose()
        self.p_bowl_in_tool = (invert_pose(T_world_tool) @ self.world.site("spoon/bowl"))[:3, 3]
        self.bias = np.zeros(2)
        cup = self.world.objects["cup"]
        above = cup.height + 0.04
        yield from self.move(lambda: self.tool_for(None, above), 1.0, tol=0.008)
        depth = 0.016 + self.rng.uniform(0.0, 0.006)
        yield from self.move(lambda: self.tool_for(None, depth), 1.0, tol=0.005)
        yield from self.hold(1.0, 0.3)
        # Look, then correct the circle's centre for where the bowl really is.
        self.bias = (self.world.site("cup/rim") - self.world.site("spoon/bowl"))[:2, 3]
        rim = self.world.site("cup/rim")[:2, 3]
        a0 = float(np.arctan2(rim[1], rim[0])) + np.pi + self.rng.uniform(-0.2, 0.2)  # the side towards the robot
        yield from self.move(lambda: self.tool_for(a0, depth, self.RADIUS_START), 1.0, tol=0.004)
        omega = 2 * np.pi / 4.0 * self.rng.uniform(0.8, 1.25)  # about 4 s a revolution
        turns = 2 * np.pi * 1.3
        for a in np.arange(omega * STEP_DT, turns, omega * STEP_DT):
            radius = self.RADIUS_START + (self.RADIUS_END - self.RADIUS_START) * a / turns
            self.cmd = self.tool_for(a0 + a, depth, radius)
            yield self.cmd, 1.0
        yield from self.move(lambda: self.tool_for(None, depth), 1.0, tol=0.005)
        yield from self.move(lambda: self.tool_for(None, above), 1.0, tol=0.008)
        yield from self.hold(1.0, 0.5)


DEMONSTRATORS: dict[str, type[Demonstrator]] = {
    "rotate-grasp-cup": RotateGraspDemo,
    "place-cup-on-saucer": PlaceHeldDemo,
    "rotate-grasp-teapot": RotateGraspDemo,
    "pour-tea": PourTeaDemo,
    "place-teapot": PlaceHeldDemo,
    "pick-spoon": PickSpoonDemo,
    "stir-spoon": StirSpoonDemo,
}


def make_demonstrator(task: SubTask, world: World, seed: int) -> Demonstrator:
    """The scripted demonstrator of ``task`` in ``world`` for the episode started from ``seed``
    (its own generator, seeded by (seed, 1): the same demonstration everywhere it is replayed)."""
    return DEMONSTRATORS[task.name](task, world, np.random.default_rng([seed, 1]))
