"""Geometry: the 6-D rotation representation (Zhou et al. 2019) used by the paper's states and actions."""

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from acpl import geometry as g

seeds = st.integers(0, 2**32 - 1)


@given(seeds)
def test_6d_round_trip_recovers_rotation(seed):
    """Section 5.1 encodes rotations as 6-D; decoding must give the same rotation back."""
    R = g.random_rotation(np.random.default_rng(seed), (5,))
    np.testing.assert_allclose(g.rotation_from_6d(g.rotation_to_6d(R)), R, atol=1e-10)


def test_6d_keeps_columns_not_rows():
    """Zhou et al. keep the first two columns; keeping rows would silently give R^T."""
    R = g.rot_z(0.3)
    x = g.rotation_to_6d(R)
    np.testing.assert_allclose(x[:3], R[:, 0])
    np.testing.assert_allclose(x[3:], R[:, 1])


@given(seeds)
@settings(max_examples=30)
def test_6d_decoder_orthonormalises_noisy_input(seed):
    """A network's noisy 6-D output still decodes to a proper rotation."""
    rng = np.random.default_rng(seed)
    x = g.rotation_to_6d(g.random_rotation(rng, (4,))) + rng.normal(scale=0.1, size=(4, 6))
    R = g.rotation_from_6d(x)
    g.check_rotation(R)


def test_torch_6d_matches_numpy():
    R = g.random_rotation(np.random.default_rng(0), (7,))
    x = g.rotation_to_6d(R) + 0.05
    Rt = g.rotation_from_6d_torch(torch.tensor(x)).numpy()
    np.testing.assert_allclose(Rt, g.rotation_from_6d(x), atol=1e-12)
    np.testing.assert_allclose(g.rotation_to_6d_torch(torch.tensor(R)).numpy(), g.rotation_to_6d(R))


def test_invert_pose_composes_to_identity():
    rng = np.random.default_rng(1)
    T = g.make_pose(g.random_rotation(rng, (3,)), rng.normal(size=(3, 3)))
    np.testing.assert_allclose(T @ g.invert_pose(T), np.broadcast_to(np.eye(4), (3, 4, 4)), atol=1e-12)


@pytest.mark.parametrize(
    "bad, match",
    [
        (np.full((3, 3), np.nan), "NaN"),
        (np.ones((3, 3)), "not orthonormal"),
        (np.diag([1.0, 1.0, -1.0]), "reflection"),
        (np.eye(4), r"shape \(\.\.\., 3, 3\)"),
    ],
)
def test_check_rotation_names_the_problem(bad, match):
    with pytest.raises(ValueError, match=match):
        g.check_rotation(bad)


def test_6d_degenerate_input_raises():
    with pytest.raises(ValueError, match="parallel"):
        g.rotation_from_6d(np.array([1.0, 0, 0, 2.0, 0, 0]))
    with pytest.raises(ValueError, match="zero first column"):
        g.rotation_from_6d(np.zeros(6))


def test_transform_points_matches_the_homogeneous_product():
    rng = np.random.default_rng(4)
    T = g.make_pose(g.random_rotation(rng), rng.normal(size=3))
    p = rng.normal(size=(5, 3))
    homogeneous = (T @ np.c_[p, np.ones(5)].T).T[:, :3]
    np.testing.assert_allclose(g.transform_points(T, p), homogeneous, atol=1e-12)
    np.testing.assert_allclose(g.transform_points(T, p[0]), homogeneous[0], atol=1e-12)
