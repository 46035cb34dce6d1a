"""What acpl's closed loop needs from the world it acts in: a :class:`Robot` and a
:class:`Perception` source.

:func:`acpl.runtime.drive` runs a policy on any pair; the simulator is one
implementation (:class:`acpl.sim.env.SimRobot`, :class:`acpl.sim.env.SimPerception`),
:mod:`acpl.replay` another (a recorded episode played back: a dry run of a policy on
data from any arm). Poses are 4x4 arrays in the robot-base (world) frame, metres.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

#: Seconds between two commands: policies are trained on 10 Hz recordings.
CONTROL_PERIOD = 0.1
#: A gripper command at or above this closes the fingers; a gripper reading above it counts as closed.
GRIPPER_CLOSED = 0.5


class Robot(Protocol):
    """An arm with a gripper, driven by end-effector pose targets at 10 Hz."""

    def tool_pose(self) -> np.ndarray:
        """``T_world_tool`` now: the tool (grasp point between the fingers), z along the fingers."""
        ...

    def gripper(self) -> float:
        """Measured closure, 0 open to 1 closed."""
        ...

    def last_command(self) -> np.ndarray:
        """The target of the last command (the tool pose before the first); the loop limits
        each command's motion from it and holds it while the affordance is not seen."""
        ...

    def command(self, T_world_target: np.ndarray, gripper: float) -> bool:
        """Move towards ``T_world_target`` with the gripper commanded ``gripper`` (0 open,
        1 closed) for one control period (returning when it is over); False when the arm
        could not (a joint limit): the loop then ends the episode."""
        ...

    def stop(self) -> None:
        """Hold still (the episode is over)."""
        ...

    # Optional: a robot on a moving base may also have
    #     def base_odometry(self) -> np.ndarray | None
    # ``T_odom_base`` now, the base in a fixed odometry frame (None on a fixed base). The loop
    # then carries an action chunk's queued targets along with the base's own motion between
    # the chunk's prediction and each command (``acpl.runtime.drive``'s ``base_compensation``),
    # and keeps what it remembers (the state's observation history, the frame's anchor) where it
    # was in the room. A robot whose arm servos trail a moving target should also lead its
    # targets by the base's motion over that lag, as the simulated arm does (``TeaEnv._base_ahead``).


class Perception(Protocol):
    """The sub-task's affordance frame, as last seen."""

    def affordance(self) -> np.ndarray | None:
        """``T_world_afford`` as last seen; None while it has never been seen."""
        ...

    def age(self) -> float:
        """Seconds since the affordance was last seen (0 for one seen every step)."""
        ...

    # Optional: a source that also sees the object in the hand has
    #     def site(self, name: str) -> np.ndarray | None
    # ``T_world_site`` of the named site (``"teapot/spout"``) as last seen. A policy whose tool is
    # a site on the held object (``PolicyConfig.tool_site``) needs it.
