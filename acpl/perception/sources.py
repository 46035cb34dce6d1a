"""Where the affordance frame comes from, by name: the trackers behind ``--perception``.

The simulator (:class:`acpl.sim.env.TeaEnv`) takes a tracker factory, ``world -> tracker``,
and knows no tracker by name; this module, above both, maps the names:

``truth``          the simulator's own poses (no tracker)
``aruco``          stickers seen by the perception camera (the world is built with them)
``aruco-2cam``     stickers seen by two perception cameras, in front and at the table's left
``aruco-3cam``     and by a third at its right
``vision``         Grounding DINO + SAM masks, DINOv2 reference points, mesh registration
``vision-oracle``  mesh registration on the simulator's masks
"""

from __future__ import annotations

from collections.abc import Callable

from acpl.errors import InputError
from acpl.sim.base import BaseSway
from acpl.sim.env import TeaEnv
from acpl.sim.instances import check_instance, instance_objects
from acpl.sim.scene import DEFAULT_ARM, PERCEPTION_CAMERAS
from acpl.sim.world import World

#: The ArUco perceptions and the cameras each sees the stickers with (``acpl.sim.scene``).
ARUCO_CAMERAS = {"aruco": PERCEPTION_CAMERAS[:1], "aruco-2cam": PERCEPTION_CAMERAS[:2], "aruco-3cam": PERCEPTION_CAMERAS}
PERCEPTION: tuple[str, ...] = ("truth", "aruco", "aruco-2cam", "aruco-3cam", "vision", "vision-oracle")


def check_perception(name: str) -> str:
    if name not in PERCEPTION:
        raise InputError(f"unknown perception {name!r}; choose one of {', '.join(PERCEPTION)}")
    return name


def wants_markers(name: str) -> bool:
    """Whether perception ``name`` needs stickers on the objects (the world is built with them)."""
    return check_perception(name) in ARUCO_CAMERAS


def tracker_factory(name: str, depth_noise: float = 0.0) -> Callable | None:
    """The ``world -> tracker`` of perception ``name`` (None for ``truth``)."""
    check_perception(name)
    if name == "truth":
        return None
    if name in ARUCO_CAMERAS:
        from acpl.perception.tracking import ArucoTracker

        return lambda world: ArucoTracker(world, cameras=ARUCO_CAMERAS[name])
    from acpl.perception.vision import make_tracker

    return lambda world: make_tracker(world, name, depth_noise)


def make_env(task, split: str = "ind", perception: str = "truth", start: str = "approach",
             world: World | None = None, depth_noise: float = 0.0, arm: str | None = None,
             instance: int = 0, base_speed: float = 0.0, base_compensation: bool = True) -> TeaEnv:
    """A :class:`TeaEnv` observing the affordance through perception ``name`` (see the module);
    ``arm`` names the arm's joint gains (``acpl.sim.scene.ARM_GAINS``); ``instance`` the
    objects' instance (``acpl.sim.instances``; 0, the nominal tea set, by default);
    ``base_speed`` > 0 (m/s) sways the robot's base during every episode
    (:class:`acpl.sim.base.BaseSway`; truth perception only), its motion compensated in the
    arm's controller unless not ``base_compensation`` (:class:`TeaEnv`)."""
    factory = tracker_factory(perception, depth_noise)
    check_instance(instance)
    if base_speed and perception != "truth":  # (a given world on a moving base: TeaEnv refuses the same)
        raise InputError(f"a moving base (base_speed {base_speed}) observes by the simulator's truth, "
                         f"not perception {perception!r}: the perception cameras stand on the floor")
    if world is not None and (instance or base_speed):
        raise InputError("give a world, or an instance and a base speed, not both (the world holds its own objects "
                         "and base)")
    if world is None and (wants_markers(perception) or instance or base_speed):
        from acpl.sim.tasks import get_task

        objects = (get_task(task) if isinstance(task, str) else task).objects
        world = World(instance_objects(objects, instance), markers=wants_markers(perception), arm=arm or DEFAULT_ARM,
                      base_motion=BaseSway(base_speed) if base_speed else None)
    return TeaEnv(task, split, world=world, perception=factory, start=start, arm=arm,
                  base_compensation=base_compensation)
