"""Task frames and the state/action encodings of the paper (Section 5.1).

A task frame ``T_world_frame`` is chosen at training time; the same world-frame
recording serves every frame. Five frames exist:

``global``        the robot base (identity).
``end-effector``  the tool pose at the most recent observation (as in UMI).
``affordance``    the tracked affordance frame at the oldest observation,
                  rotating with the object.
``oriented``      the affordance position, z up, turned about z so that its x-axis
                  (the funnel), projected on the table, points at the tool's
                  position at the start of the sub-task (acpl's default).
``oriented-alg1`` the paper's Algorithm 1 verbatim: the minimal rotation taking x
                  onto the direction to the tool's start, which keeps no axis
                  vertical (a motion learned in it tilts with the placement).
``oriented-yaw``  the variant in the authors' code: the affordance frame made
                  z-up, then turned about z to face a per-sub-task reference point.

An affordance frame is built on the affordance's pose at the history's oldest
observation, or (``frame_pose``'s ``T_world_afford_start``) where it stood when
the sub-task began.

``oriented`` and ``oriented-alg1`` face the same anchor; they differ only in
the rotation that turns x towards it. ``oriented`` and ``oriented-yaw`` share
the rotation and differ only in the anchor.

States (per observation): tool position (3), tool rotation 6-D (6), affordance
rotation 6-D (6; of a round affordance only its tilt, :func:`untwisted`), gripper
(1) = 16-D; ``global`` and ``end-effector`` add the affordance position (3) = 19-D. Actions: end-effector position (3), rotation
6-D (6), gripper command (1), self-progress (1) = 11-D. Actions are absolute
poses in the frame, not deltas.

The "tool" of a state and an action is the grasp point between the fingers by
default (the paper's). A policy may instead take a site on the object it holds (a
teapot's spout: ``PolicyConfig.tool_site``): the state then shows that site's pose
and the actions are targets for it, turned into end-effector targets through the
object's pose in the hand as last measured (:func:`site_targets`,
:func:`ee_targets`), so a grasp that turned in the fingers moves the hand, not the
spout.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from acpl.errors import InputError
from acpl.geometry import (
    check_pose,
    check_rotation,
    check_shape,
    invert_pose,
    make_pose,
    rot_z,
    rotation_from_6d,
    rotation_to_6d,
    skew,
)

FrameName = Literal["global", "end-effector", "affordance", "oriented", "oriented-alg1", "oriented-yaw"]
FRAMES: tuple[str, ...] = ("global", "end-effector", "affordance", "oriented", "oriented-alg1", "oriented-yaw")
#: Frames whose origin is the affordance; their states leave its position out.
AFFORDANCE_FRAMES: tuple[str, ...] = ("affordance", "oriented", "oriented-alg1", "oriented-yaw")
#: Frames turned to face a world anchor, and the anchor each faces.
ANCHORED_FRAMES: dict[str, str] = {"oriented": "tool_start", "oriented-alg1": "tool_start", "oriented-yaw": "reference"}
ACTION_DIM = 11


class StateLayout:
    """Where each quantity sits on the last axis of a state (one observation)."""

    TOOL_POSITION = slice(0, 3)  # m, in the frame
    TOOL_ROTATION = slice(3, 9)  # 6-D (the first two columns of R_frame_tool)
    AFFORD_ROTATION = slice(9, 15)  # 6-D, R_frame_afford
    GRIPPER = 15  # 0 open, 1 closed
    AFFORD_POSITION = slice(16, 19)  # m; only in frames whose origin is not the affordance
    #: a held object's site (``PolicyConfig.held_site``): its position (m) then its 6-D rotation in the
    #: frame, the ``HELD_DIM`` entries after the tool, affordance and gripper (:func:`held_offset`)
    HELD_DIM = 9
    CLOCK = -1  # s since the sub-task began; the last entry, only for policies with a clock (PolicyConfig.clock)
    POSES = slice(0, 15)  # every pose entry (what augmentation perturbs)
    ROTATIONS = slice(3, 15)  # both 6-D rotations (entries in [-1, 1])


class ActionLayout:
    """Where each quantity sits on the last axis of an action."""

    POSITION = slice(0, 3)  # m, end-effector target in the frame
    ROTATION = slice(3, 9)  # 6-D
    GRIPPER = 9  # command, >= 0.5 closes
    PROGRESS = 10  # self-progress in [0, 1]


S, A = StateLayout, ActionLayout
#: Points closer than this (metres) define no direction.
COINCIDENT_TOL = 1e-6
#: |sin| below which the funnel direction counts as (anti)parallel to x.
PARALLEL_TOL = 1e-9


#: Frames whose x-z plane is vertical and holds the direction they face: a task that is the same
#: seen in a mirror through that plane (a handle turned +a or -a from facing) may be learnt from
#: its demonstrations and their reflections (:func:`mirrored`, ``PolicyConfig.mirror``).
MIRROR_FRAMES: tuple[str, ...] = ("oriented", "oriented-yaw")
#: Entries of a 3-vector and of a 6-D rotation (first column, then second) that the reflection
#: y -> -y through the frame's x-z plane negates: a vector's y; for R' = M R M with
#: M = diag(1, -1, 1), the first column's y and the second column's x and z.
_MIRROR_VECTOR = np.array([1.0, -1.0, 1.0])
_MIRROR_6D = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])


def mirrored(x: np.ndarray, kind: Literal["state", "action"], frame: str, held: bool = False) -> np.ndarray:
    """States (``kind="state"``, :class:`StateLayout` of ``frame``, with ``held`` entries) or actions
    (:class:`ActionLayout`) ``(..., D)`` as they are in a world reflected through the frame's x-z
    plane: every pose ``T`` becomes ``M T M`` with ``M = diag(1, -1, 1, 1)``; the gripper, the
    progress and the clock stay. For a frame in ``MIRROR_FRAMES`` that is the frame the mirrored
    world builds (its origin, its z-axis and the point it faces lie in the plane)."""
    if check_frame(frame) not in MIRROR_FRAMES:
        raise InputError(f"frame {frame!r} has no vertical x-z plane facing its anchor to mirror through; "
                         f"mirror only in {', '.join(MIRROR_FRAMES)}")
    if kind not in ("state", "action"):
        raise InputError(f"mirrored takes kind 'state' or 'action', got {kind!r}")
    x = np.array(x, dtype=np.float64, copy=True)
    if kind == "action":
        x[..., ActionLayout.POSITION] *= _MIRROR_VECTOR
        x[..., ActionLayout.ROTATION] *= _MIRROR_6D
        return x
    x[..., StateLayout.TOOL_POSITION] *= _MIRROR_VECTOR
    x[..., StateLayout.TOOL_ROTATION] *= _MIRROR_6D
    x[..., StateLayout.AFFORD_ROTATION] *= _MIRROR_6D  # every mirror frame is centred on the affordance
    if held:
        h = held_offset(frame)
        x[..., h:h + 3] *= _MIRROR_VECTOR
        x[..., h + 3:h + StateLayout.HELD_DIM] *= _MIRROR_6D
    return x


def state_dim(frame: str, held: bool = False) -> int:
    """State size per observation for ``frame``: 16 for affordance frames, else 19, and
    ``StateLayout.HELD_DIM`` more with a ``held`` site."""
    check_frame(frame)
    return (16 if frame in AFFORDANCE_FRAMES else 19) + (StateLayout.HELD_DIM if held else 0)


def held_offset(frame: str) -> int:
    """Where a held site's entries begin in a state of ``frame`` (``StateLayout.HELD_DIM`` of them)."""
    return state_dim(frame)


def frame_anchor(frame: str, p_world_tool_start: np.ndarray, p_world_reference: np.ndarray) -> np.ndarray | None:
    """The world point ``frame`` faces (``ANCHORED_FRAMES``): the tool's start position,
    the sub-task's reference point, or None for a frame that faces nothing."""
    kind = ANCHORED_FRAMES.get(check_frame(frame))
    if kind is None:
        return None
    return p_world_reference if kind == "reference" else p_world_tool_start


def check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise InputError(f"unknown frame {frame!r}; choose one of {', '.join(FRAMES)}")
    return frame


def _direction(p_from: np.ndarray, p_to: np.ndarray, what: str) -> np.ndarray:
    d = p_to - p_from
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    if np.any(n < COINCIDENT_TOL):
        i = tuple(np.argwhere(n[..., 0] < COINCIDENT_TOL)[0])
        raise InputError(
            f"{what}: points coincide within {COINCIDENT_TOL} m "
            f"(p_a={np.round(p_from[i], 6).tolist()}, p_b={np.round(p_to[i], 6).tolist()})"
        )
    return d / n


def funnel_rotation(p_tool: np.ndarray, p_afford: np.ndarray) -> np.ndarray:
    """Algorithm 1: the minimal rotation taking [1, 0, 0] to the unit vector
    ``d = (p_tool - p_afford) / |p_tool - p_afford|``.

    Both positions ``(..., 3)`` are in one frame (the robot base). Returns
    ``R_world_oriented`` of shape ``(..., 3, 3)``, whose x-axis is ``d``.
    Raises ValueError when the points coincide (closer than ``COINCIDENT_TOL``).
    When ``d`` is antiparallel to x the minimal rotation is not unique; the
    rotation by pi about +z is returned so that z stays up.
    """
    p_tool = check_shape(p_tool, (3,), "p_tool")
    p_afford = check_shape(p_afford, (3,), "p_afford")
    d = _direction(p_afford, p_tool, "funnel_rotation")
    x = np.array([1.0, 0.0, 0.0])
    r = np.cross(x, d)
    sin = np.linalg.norm(r, axis=-1)
    cos = d[..., 0]
    safe = sin > PARALLEL_TOL
    r_norm = np.where(safe[..., None], r / np.where(safe, sin, 1.0)[..., None], 0.0)
    K = skew(r_norm)
    R = np.eye(3) + sin[..., None, None] * K + (1.0 - cos)[..., None, None] * (K @ K)
    anti = (~safe) & (cos < 0)
    if np.any(anti):
        R = np.where(anti[..., None, None], rot_z(np.pi), R)
    return R


def yaw_funnel_rotation(
    R_afford: np.ndarray, p_reference: np.ndarray, p_afford: np.ndarray, check: bool = True
) -> np.ndarray:
    """The authors' variant: make the affordance frame z-up (minimal rotation of
    its z-axis onto +z), then turn it about z so that its x-axis, projected on
    the table, points at ``p_reference``: yaw = atan2(d_y, d_x) with
    ``d = p_reference - p_afford``.

    The two steps compose to ``Rz(yaw)`` whatever ``R_afford`` is, so the result
    is computed directly; ``R_afford`` is still validated. Raises ValueError when
    the reference is directly above or below the affordance (no heading).
    """
    if check:
        check_rotation(R_afford, "R_afford")
    p_reference = check_shape(p_reference, (3,), "p_reference")
    p_afford = check_shape(p_afford, (3,), "p_afford")
    d = p_reference - p_afford
    if np.any(np.linalg.norm(d[..., :2], axis=-1) < COINCIDENT_TOL):
        raise InputError(
            "yaw_funnel_rotation: the reference is directly above or below the affordance "
            f"(horizontal distance < {COINCIDENT_TOL} m), so no heading is defined"
        )
    return rot_z(np.arctan2(d[..., 1], d[..., 0]))


def untwisted(R_frame_afford: np.ndarray) -> np.ndarray:
    """A round affordance's rotation ``(..., 3, 3)`` with its turn about its own z-axis
    taken out: the same z-axis, and the x-axis the frame's x projected on the plane
    normal to it (the frame's y where x is along z). A rim, a saucer or a coaster looks
    the same at every turn, so only its tilt tells a policy anything; its turn
    (the handle's direction, for a cup's rim) is a nuisance that demonstrations
    spread over it can teach a dependence on (docs/generalisation). An upright
    affordance in a z-up frame becomes the identity."""
    z = R_frame_afford[..., :, 2]
    ex = np.broadcast_to(np.array([1.0, 0.0, 0.0]), z.shape)
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), z.shape)
    ref = np.where((np.abs(z[..., 0]) > 0.9)[..., None], ey, ex)
    x = ref - np.sum(ref * z, axis=-1, keepdims=True) * z
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=-1)


def frame_pose(
    frame: str,
    T_world_tool: np.ndarray,
    T_world_afford: np.ndarray,
    p_world_anchor: np.ndarray | None = None,
    check: bool = True,
    T_world_afford_start: np.ndarray | None = None,
) -> np.ndarray:
    """The task frame ``T_world_frame`` of an observation history.

    ``T_world_tool`` and ``T_world_afford`` are ``(..., n_obs, 4, 4)``, oldest
    first. ``p_world_anchor`` ``(..., 3)`` is the world point the oriented
    frames face (the tool's start position for ``oriented`` and
    ``oriented-alg1``, the sub-task's reference for ``oriented-yaw``; see
    ``ANCHORED_FRAMES``); other frames ignore it. ``T_world_afford_start``
    ``(..., 4, 4)``: the affordance's pose when the sub-task began; given, the
    affordance frames are built on it instead of on the oldest observation, so
    they stay where the affordance stood (``PolicyConfig.hold_frame``: a spoon's
    handle rides up in the hand, and a frame riding with it cannot see the lift).
    Returns ``(..., 4, 4)``. ``check=False`` skips pose validation for inputs already
    validated (the data pipeline checks each episode once).
    """
    check_frame(frame)
    if check:
        T_world_tool = check_pose(T_world_tool, "T_world_tool")
        T_world_afford = check_pose(T_world_afford, "T_world_afford")
    if T_world_tool.ndim < 3 or T_world_tool.shape != T_world_afford.shape:
        raise InputError(
            "T_world_tool and T_world_afford must both be (..., n_obs, 4, 4), got "
            f"{T_world_tool.shape} and {T_world_afford.shape}"
        )
    if frame == "global":
        return np.broadcast_to(np.eye(4), T_world_tool.shape[:-3] + (4, 4)).copy()
    if frame == "end-effector":
        return T_world_tool[..., -1, :, :].copy()
    if T_world_afford_start is None:
        T_world_afford0 = T_world_afford[..., 0, :, :]
    else:
        T_world_afford0 = check_pose(T_world_afford_start, "T_world_afford_start") if check else T_world_afford_start
        if T_world_afford0.shape != T_world_afford.shape[:-3] + (4, 4):
            raise InputError(f"T_world_afford_start must be {T_world_afford.shape[:-3] + (4, 4)} (one pose per history), "
                             f"got {T_world_afford0.shape}")
    if frame == "affordance":
        return T_world_afford0.copy()
    if p_world_anchor is None:
        raise InputError(f"frame {frame!r} needs p_world_anchor")
    p_afford = T_world_afford0[..., :3, 3]
    if frame == "oriented-alg1":
        R = funnel_rotation(p_world_anchor, p_afford)
    else:
        R = yaw_funnel_rotation(T_world_afford0[..., :3, :3], p_world_anchor, p_afford, check)
    return make_pose(R, p_afford)


def encode_state(
    frame: str,
    T_world_frame: np.ndarray,
    T_world_tool: np.ndarray,
    T_world_afford: np.ndarray,
    gripper: np.ndarray,
    check: bool = True,
    round_afford: bool = False,
    T_world_held: np.ndarray | None = None,
) -> np.ndarray:
    """States ``(..., n_obs, D)`` of an observation history in ``T_world_frame``.

    ``T_world_frame`` is ``(..., 4, 4)`` (one frame per history), the poses are
    ``(..., n_obs, 4, 4)`` and ``gripper`` is ``(..., n_obs)`` (0 open, 1 closed).
    ``round_afford``: the affordance is round about its z-axis, and its rotation
    enters :func:`untwisted` (``PolicyConfig.round_afford``). ``T_world_held``
    ``(..., n_obs, 4, 4)``: a site on the held object (``PolicyConfig.held_site``), shown in
    the frame after the rest (``StateLayout.HELD_DIM`` entries): how the object sits in the hand.
    """
    check_frame(frame)
    if check:
        T_world_frame = check_pose(T_world_frame, "T_world_frame")
        T_world_tool = check_pose(T_world_tool, "T_world_tool")
        T_world_afford = check_pose(T_world_afford, "T_world_afford")
        if T_world_held is not None:
            T_world_held = check_pose(T_world_held, "T_world_held")
    T_frame_world = invert_pose(T_world_frame)[..., None, :, :]
    T_frame_tool = T_frame_world @ T_world_tool
    T_frame_afford = T_frame_world @ T_world_afford
    gripper = check_shape(np.asarray(gripper)[..., None], (1,), "gripper")
    out = np.empty(T_frame_tool.shape[:-2] + (state_dim(frame, held=T_world_held is not None),))
    out[..., S.TOOL_POSITION] = T_frame_tool[..., :3, 3]
    out[..., S.TOOL_ROTATION] = rotation_to_6d(T_frame_tool[..., :3, :3])
    R_frame_afford = T_frame_afford[..., :3, :3]
    out[..., S.AFFORD_ROTATION] = rotation_to_6d(untwisted(R_frame_afford) if round_afford else R_frame_afford)
    out[..., S.GRIPPER] = gripper[..., 0]
    if frame not in AFFORDANCE_FRAMES:
        out[..., S.AFFORD_POSITION] = T_frame_afford[..., :3, 3]
    if T_world_held is not None:
        if T_world_held.shape != T_world_tool.shape:
            raise InputError(f"T_world_held must be shaped like T_world_tool {T_world_tool.shape}, got {T_world_held.shape}")
        T_frame_held = T_frame_world @ T_world_held
        k = held_offset(frame)
        out[..., k:k + 3] = T_frame_held[..., :3, 3]
        out[..., k + 3:k + S.HELD_DIM] = rotation_to_6d(T_frame_held[..., :3, :3])
    return out


def encode_action(
    T_world_frame: np.ndarray,
    T_world_ee: np.ndarray,
    gripper: np.ndarray,
    progress: np.ndarray,
    check: bool = True,
) -> np.ndarray:
    """Actions ``(..., n, 11)`` from end-effector targets ``(..., n, 4, 4)``,
    gripper commands ``(..., n)`` and self-progress ``(..., n)`` in [0, 1]."""
    if check:
        T_world_frame = check_pose(T_world_frame, "T_world_frame")
        T_world_ee = check_pose(T_world_ee, "T_world_ee")
    T_frame_ee = invert_pose(T_world_frame)[..., None, :, :] @ T_world_ee
    gripper = check_shape(np.asarray(gripper)[..., None], (1,), "gripper")
    progress = check_shape(np.asarray(progress)[..., None], (1,), "progress")
    out = np.empty(T_frame_ee.shape[:-2] + (ACTION_DIM,))
    out[..., A.POSITION] = T_frame_ee[..., :3, 3]
    out[..., A.ROTATION] = rotation_to_6d(T_frame_ee[..., :3, :3])
    out[..., A.GRIPPER] = gripper[..., 0]
    out[..., A.PROGRESS] = progress[..., 0]
    return out


def site_targets(T_world_ee: np.ndarray, T_tool_site: np.ndarray) -> np.ndarray:
    """Where a held object's site goes when the end effector goes to ``T_world_ee``
    ``(..., n, 4, 4)``, the object sitting in the hand at ``T_tool_site`` ``(..., 4, 4)``
    (one grasp per chunk): ``T_world_site = T_world_ee @ T_tool_site``."""
    return T_world_ee @ T_tool_site[..., None, :, :]


def ee_targets(T_world_site: np.ndarray, T_tool_site: np.ndarray) -> np.ndarray:
    """Invert :func:`site_targets`: the end-effector targets ``(..., n, 4, 4)`` that put the
    held object's site at ``T_world_site`` with the object at ``T_tool_site`` in the hand."""
    return T_world_site @ invert_pose(T_tool_site)[..., None, :, :]


def decode_action(
    T_world_frame: np.ndarray, action: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Invert :func:`encode_action`: ``(T_world_ee, gripper, progress)``.

    ``action`` is ``(..., n, 11)`` in the frame ``T_world_frame`` ``(..., 4, 4)``.
    The 6-D part is re-orthonormalised, so a network's raw output decodes to a
    valid pose.
    """
    action = check_shape(action, (ACTION_DIM,), "action")
    T_world_frame = check_pose(T_world_frame, "T_world_frame")
    T_frame_ee = make_pose(rotation_from_6d(action[..., A.ROTATION]), action[..., A.POSITION])
    T_world_ee = T_world_frame[..., None, :, :] @ T_frame_ee
    return T_world_ee, action[..., A.GRIPPER], action[..., A.PROGRESS]
