"""SE(3) helpers on plain arrays.

Every pose is a homogeneous matrix ``T_a_b`` of shape ``(..., 4, 4)``: it maps
points written in frame ``b`` into frame ``a`` (``p_a = T_a_b @ p_b``), so a
product ``T_a_b @ T_b_c`` reads ``T_a_c``. Rotations are ``(..., 3, 3)``,
positions ``(..., 3)`` in metres. All functions broadcast over leading
dimensions.

The 6-D rotation representation is Zhou et al. (2019): the first two
*columns* of the rotation matrix, concatenated as ``[c0, c1]``.
"""

from __future__ import annotations

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from acpl.errors import InputError

#: Largest |R^T R - I| entry accepted as orthonormal.
ORTHONORMAL_TOL = 1e-4


def check_finite(x: np.ndarray, name: str) -> np.ndarray:
    """Return ``x`` as a float array; raise ValueError if it holds NaN or inf."""
    x = np.asarray(x, dtype=np.float64)
    if not np.all(np.isfinite(x)):
        raise InputError(f"{name} contains NaN or infinite values")
    return x


def check_shape(x: np.ndarray, tail: tuple[int, ...], name: str) -> np.ndarray:
    """Return ``x`` as a finite float array whose trailing shape is ``tail``."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim < len(tail) or x.shape[x.ndim - len(tail):] != tail:
        want = "(..., " + ", ".join(map(str, tail)) + ")"
        raise InputError(f"{name} must have shape {want}, got {x.shape}")
    return check_finite(x, name)


def check_rotation(R: np.ndarray, name: str = "R", tol: float = ORTHONORMAL_TOL) -> np.ndarray:
    """Validate ``(..., 3, 3)`` rotations: finite, orthonormal, det +1."""
    R = check_shape(R, (3, 3), name)
    E = np.swapaxes(R, -1, -2) @ R
    E[..., [0, 1, 2], [0, 1, 2]] -= 1.0
    err = max(E.max(initial=0.0), -E.min(initial=0.0))
    if err > tol:
        raise InputError(f"{name} is not orthonormal (max |R^T R - I| = {err:.2e} > {tol:.0e})")
    # For an orthonormal matrix det = c2 . (c0 x c1) is +1 or -1.
    c0, c1, c2 = R[..., :, 0], R[..., :, 1], R[..., :, 2]
    det = (
        c2[..., 0] * (c0[..., 1] * c1[..., 2] - c0[..., 2] * c1[..., 1])
        + c2[..., 1] * (c0[..., 2] * c1[..., 0] - c0[..., 0] * c1[..., 2])
        + c2[..., 2] * (c0[..., 0] * c1[..., 1] - c0[..., 1] * c1[..., 0])
    )
    if np.any(det < 0):
        raise InputError(f"{name} is a reflection (det = -1), not a rotation")
    return R


def check_pose(T: np.ndarray, name: str = "T", tol: float = ORTHONORMAL_TOL) -> np.ndarray:
    """Validate ``(..., 4, 4)`` homogeneous poses with a rotation block."""
    T = check_shape(T, (4, 4), name)
    last = T[..., 3, :]
    if np.abs(last[..., :3]).max(initial=0.0) > tol or np.abs(last[..., 3] - 1.0).max(initial=0.0) > tol:
        raise InputError(f"{name} last row must be [0, 0, 0, 1]")
    check_rotation(T[..., :3, :3], f"{name}[..., :3, :3]", tol)
    return T


def make_pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Stack rotation ``(..., 3, 3)`` and position ``(..., 3)`` into ``(..., 4, 4)``."""
    R = np.asarray(R, dtype=np.float64)
    p = np.asarray(p, dtype=np.float64)
    batch = np.broadcast_shapes(R.shape[:-2], p.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = p
    T[..., 3, 3] = 1.0
    return T


def invert_pose(T_a_b: np.ndarray) -> np.ndarray:
    """Return ``T_b_a`` using the rotation transpose (no general inverse)."""
    R_t = np.swapaxes(T_a_b[..., :3, :3], -1, -2)
    return make_pose(R_t, -(R_t @ T_a_b[..., :3, 3, None])[..., 0])


def transform_points(T_a_b: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    """Points ``p_b`` (3,) or (N, 3), given in frame b, expressed in frame a: ``R_a_b p + t_a_b``."""
    p_b = np.asarray(p_b)
    if p_b.ndim == 1:
        return T_a_b[:3, :3] @ p_b + T_a_b[:3, 3]
    return p_b @ T_a_b[:3, :3].T + T_a_b[:3, 3]


def rebase(T_odom_base_then: np.ndarray, T_odom_base_now: np.ndarray, T_then_x: np.ndarray) -> np.ndarray:
    """``T_now_x``: a pose given in a moving base's frame as it stood then, in its frame now
    (both base poses in one fixed frame ``odom``), so the pose stays where it is in the room."""
    return invert_pose(T_odom_base_now) @ T_odom_base_then @ T_then_x


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v]_x`` of ``(..., 3)`` vectors, shape ``(..., 3, 3)``."""
    v = np.asarray(v, dtype=np.float64)
    K = np.zeros(v.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -v[..., 2], v[..., 1]
    K[..., 1, 0], K[..., 1, 2] = v[..., 2], -v[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -v[..., 1], v[..., 0]
    return K


def rot_z(yaw: np.ndarray) -> np.ndarray:
    """Rotation about +z by ``yaw`` radians, shape ``(..., 3, 3)``."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros(yaw.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    R[..., 2, 2] = 1.0
    return R


def axis_angle(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rodrigues' formula for unit ``axis`` ``(..., 3)`` and ``angle`` ``(...)`` in radians."""
    K = skew(axis)
    angle = np.asarray(angle, dtype=np.float64)[..., None, None]
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def rotation_angle(R: np.ndarray) -> np.ndarray:
    """Angle in radians of rotations ``(..., 3, 3)``, in [0, pi]."""
    cos = (np.trace(R, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def yaw_of(R: np.ndarray) -> np.ndarray:
    """Heading in radians of the x-axis of ``R`` projected on the xy-plane."""
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def rotation_to_6d(R: np.ndarray) -> np.ndarray:
    """``(..., 3, 3)`` rotations to ``(..., 6)``: first column, then second column."""
    R = check_shape(R, (3, 3), "R")
    return np.concatenate([R[..., :, 0], R[..., :, 1]], axis=-1)


def rotation_from_6d(x: np.ndarray) -> np.ndarray:
    """``(..., 6)`` to rotations by Gram-Schmidt on the two stored columns.

    Raises ValueError when a column is zero or the two are parallel, since no
    rotation is defined then.
    """
    x = check_shape(x, (6,), "x")
    a, b = x[..., :3], x[..., 3:]
    na = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(na < 1e-9):
        raise InputError("6-D rotation has a zero first column")
    c0 = a / na
    b = b - np.sum(c0 * b, axis=-1, keepdims=True) * c0
    nb = np.linalg.norm(b, axis=-1, keepdims=True)
    if np.any(nb < 1e-9):
        raise InputError("6-D rotation has parallel columns")
    c1 = b / nb
    c2 = np.cross(c0, c1)
    return np.stack([c0, c1, c2], axis=-1)


def rotation_from_6d_torch(x: torch.Tensor) -> torch.Tensor:
    """Torch twin of :func:`rotation_from_6d` (differentiable, no validation)."""
    a, b = x[..., :3], x[..., 3:]
    c0 = torch.nn.functional.normalize(a, dim=-1)
    c1 = torch.nn.functional.normalize(b - (c0 * b).sum(-1, keepdim=True) * c0, dim=-1)
    c2 = torch.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], dim=-1)


def rotation_to_6d_torch(R: torch.Tensor) -> torch.Tensor:
    """Torch twin of :func:`rotation_to_6d`."""
    return torch.cat([R[..., :, 0], R[..., :, 1]], dim=-1)


def random_rotation(rng: np.random.Generator, size: tuple[int, ...] = ()) -> np.ndarray:
    """Uniformly random rotations (from normalised Gaussian quaternions)."""
    q = rng.normal(size=size + (4,))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_to_matrix(q)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Unit quaternions ``(..., 4)`` in MuJoCo's (w, x, y, z) order to rotations."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def interpolate_pose(T_a: np.ndarray, T_b: np.ndarray, f: float) -> np.ndarray:
    """Pose a fraction ``f`` in [0, 1] of the way from ``T_a`` to ``T_b`` (lerp + slerp)."""
    rv = Rotation.from_matrix(T_a[:3, :3].T @ T_b[:3, :3]).as_rotvec()
    R = T_a[:3, :3] @ Rotation.from_rotvec(f * rv).as_matrix()
    return make_pose(R, (1.0 - f) * T_a[:3, 3] + f * T_b[:3, 3])


def mean_pose(T: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted mean of poses ``T`` ``(n, 4, 4)``: the weighted mean of their positions and the
    weighted chordal mean of their rotations (``scipy``'s ``Rotation.mean``). ``weights`` ``(n,)``
    are >= 0 with a positive sum."""
    w = np.asarray(weights, dtype=float)
    if w.shape != (len(T),) or (w < 0).any() or not w.sum() > 0:
        raise ValueError(f"weights must be {len(T)} numbers >= 0 with a positive sum, got {weights!r}")
    R = Rotation.from_matrix(T[:, :3, :3]).mean(weights=w).as_matrix()
    return make_pose(R, (w[:, None] * T[:, :3, 3]).sum(0) / w.sum())


def step_towards(T_from: np.ndarray, T_to: np.ndarray, max_dist: float, max_angle: float) -> np.ndarray:
    """Pose at most ``max_dist`` (m) and ``max_angle`` (rad) from ``T_from`` towards ``T_to``."""
    dp = T_to[:3, 3] - T_from[:3, 3]
    n = np.linalg.norm(dp)
    p = T_from[:3, 3] + (dp if n <= max_dist else dp * max_dist / n)
    rv = Rotation.from_matrix(T_from[:3, :3].T @ T_to[:3, :3]).as_rotvec()
    a = np.linalg.norm(rv)
    if a > max_angle:
        rv *= max_angle / a
    return make_pose(T_from[:3, :3] @ Rotation.from_rotvec(rv).as_matrix(), p)
