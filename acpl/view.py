"""A 3-D view of an episode with rerun (rerun-sdk, an optional extra): ``acpl render
... --rerun FILE.rrd``, then ``rerun FILE.rrd``.

Logged on the ``step`` timeline (10 Hz), in the robot-base (world) frame, metres:

``world/tool``            T_world_tool (axes 5 cm)
``world/affordance``      the sub-task's affordance frame (axes 4 cm)
``world/frame``           the policy's task frame (a demonstration: ``oriented``), axes 6 cm
``world/objects/<name>``  every object's pose, with a labelled point at its origin
``world/chunk``           each predicted action chunk's end-effector path (a rollout)
``plots/gripper``         measured closure; ``plots/progress`` the predicted progress
``camera/scene``          the scene camera, JPEG (``images=True``)
"""

from __future__ import annotations

import numpy as np

from acpl import frames as F
from acpl.errors import InputError


def _rerun():
    try:
        import rerun as rr
    except ImportError as e:
        raise InputError("--rerun needs rerun-sdk, an optional extra: pip install 'acpl[view]'") from e
    return rr


class RerunLog:
    """Writes one episode of ``env`` (a :class:`acpl.sim.env.TeaEnv`) to ``path`` (.rrd).
    ``hold_frame``: the frame drawn stays where the affordance was first seen
    (``PolicyConfig.hold_frame``), as the policy's does."""

    def __init__(self, path: str, env, frame: str = "oriented", images: bool = True, hold_frame: bool = False):
        if not str(path).endswith(".rrd"):
            raise InputError(f"a rerun recording's file must end in .rrd, got {path!r}")
        F.check_frame(frame)
        self.rr = _rerun()
        self.env, self.frame, self.images = env, frame, images
        self.rec = self.rr.RecordingStream("acpl", recording_id=f"{env.task.name}")
        self.rec.save(path)
        self._renderer = None
        self.hold_frame, self._T_world_afford_start = hold_frame, None
        rr = self.rr
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        for name, axes in (("tool", 0.05), ("affordance", 0.04), ("frame", 0.06)):
            self.rec.log(f"world/{name}", rr.TransformAxes3D(axes), static=True)

    def _pose(self, entity: str, T: np.ndarray) -> None:
        self.rec.log(entity, self.rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))

    def step(self) -> None:
        """Log the world as it is now, at the environment's step."""
        rr, env = self.rr, self.env
        self.rec.set_time("step", sequence=int(env.steps))
        obs = env.observation()
        self._pose("world/tool", obs["T_world_tool"])
        if obs["T_world_afford"] is not None:
            self._pose("world/affordance", obs["T_world_afford"])
            if self.hold_frame and self._T_world_afford_start is None:
                self._T_world_afford_start = obs["T_world_afford"]
            anchor = F.frame_anchor(self.frame, env.p_world_tool_start, env.p_world_reference)
            T_frame = F.frame_pose(self.frame, obs["T_world_tool"][None], obs["T_world_afford"][None], anchor,
                                   T_world_afford_start=self._T_world_afford_start)
            self._pose("world/frame", T_frame)
        for name in env.world.objects:
            T = env.world.object_pose(name)
            self._pose(f"world/objects/{name}", T)
            self.rec.log(f"world/objects/{name}/origin", rr.Points3D([[0.0, 0.0, 0.0]], radii=0.004, labels=[name]))
        self.rec.log("plots/gripper", rr.Scalars(float(obs["gripper"])))
        if self.images:
            import mujoco

            if self._renderer is None:
                self._renderer = mujoco.Renderer(env.world.model, 240, 320)
            self.rec.log("camera/scene", rr.Image(env.world.render(self._renderer)).compress(jpeg_quality=80))

    def chunk(self, T_world_ee: np.ndarray) -> None:
        """Log a predicted chunk's end-effector positions (H, 4, 4) as a path, at the step it
        was predicted."""
        self.rec.set_time("step", sequence=int(self.env.steps))
        self.rec.log("world/chunk", self.rr.LineStrips3D([T_world_ee[:, :3, 3]], radii=0.002))

    def progress(self, first_step: int, progress: list[float]) -> None:
        """Log a rollout's predicted progress, one value per executed step from ``first_step``."""
        for i, p in enumerate(progress):
            self.rec.set_time("step", sequence=first_step + i)
            self.rec.log("plots/progress", self.rr.Scalars(float(p)))

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
        self.rec.flush()
        self.rec.disconnect()
