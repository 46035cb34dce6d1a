"""Task frames: Algorithm 1, the authors' yaw variant, and the encodings of Section 5.1."""

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from acpl import frames as F
from acpl import geometry as g
from acpl.errors import InputError

coords = st.floats(-2.0, 2.0, allow_nan=False)
points = st.tuples(coords, coords, coords).map(np.array)
seeds = st.integers(0, 2**32 - 1)
X = np.array([1.0, 0.0, 0.0])


@given(points, points)
def test_funnel_maps_x_to_direction(p_tool, p_afford):
    """Algorithm 1: R_align @ [1,0,0] = d_norm, with R orthonormal and det +1."""
    assume(np.linalg.norm(p_tool - p_afford) > 1e-3)
    R = F.funnel_rotation(p_tool, p_afford)
    d = (p_tool - p_afford) / np.linalg.norm(p_tool - p_afford)
    np.testing.assert_allclose(R @ X, d, atol=1e-9)
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-9)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.all(np.isfinite(R))


@given(points, points)
def test_funnel_is_the_minimal_rotation(p_tool, p_afford):
    """Algorithm 1 rotates about x cross d by the angle between them: no extra twist."""
    assume(np.linalg.norm(p_tool - p_afford) > 1e-3)
    d = (p_tool - p_afford) / np.linalg.norm(p_tool - p_afford)
    assume(d[0] > -0.999)  # antiparallel has no unique minimal rotation
    R = F.funnel_rotation(p_tool, p_afford)
    angle_between = np.arccos(np.clip(d[0], -1, 1))
    assert g.rotation_angle(R) == pytest.approx(angle_between, abs=1e-6)
    axis = np.cross(X, d)
    if np.linalg.norm(axis) > 1e-6:  # the rotation axis is fixed by R
        np.testing.assert_allclose(R @ axis, axis, atol=1e-9)


def test_funnel_antiparallel_is_pi_about_z():
    """d = -x has infinitely many minimal rotations; the one about +z keeps z up."""
    R = F.funnel_rotation(np.array([-1.0, 0, 0]), np.zeros(3))
    np.testing.assert_allclose(R, g.rot_z(np.pi), atol=1e-12)
    R = F.funnel_rotation(np.array([1.0, 0, 0]), np.zeros(3))
    np.testing.assert_allclose(R, np.eye(3), atol=1e-12)


def test_funnel_coincident_points_raise_and_name_them():
    with pytest.raises(ValueError, match=r"coincide.*0\.1"):
        F.funnel_rotation(np.array([0.1, 0.2, 0.3]), np.array([0.1, 0.2, 0.3]))


def test_funnel_vectorised_matches_loop():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 6, 3))
    R = F.funnel_rotation(a, b)
    for i in range(6):
        np.testing.assert_allclose(R[i], F.funnel_rotation(a[i], b[i]))


@given(seeds)
@settings(max_examples=30)
def test_yaw_funnel_is_z_up_and_faces_reference(seed):
    """Authors' variant: the frame's z is world z and its x points at the reference in the table plane."""
    rng = np.random.default_rng(seed)
    R_aff = g.random_rotation(rng)
    p_ref, p_aff = rng.normal(size=(2, 3))
    R = F.yaw_funnel_rotation(R_aff, p_ref, p_aff)
    np.testing.assert_allclose(R[:, 2], [0, 0, 1], atol=1e-12)
    d = (p_ref - p_aff)[:2]
    np.testing.assert_allclose(R[:2, 0], d / np.linalg.norm(d), atol=1e-9)


def test_yaw_funnel_reference_above_raises():
    with pytest.raises(ValueError, match="directly above or below"):
        F.yaw_funnel_rotation(np.eye(3), np.array([0.2, 0.1, 0.9]), np.array([0.2, 0.1, 0.0]))


# ---- encodings ---------------------------------------------------------------


def random_episode(rng, n_obs=3, n_act=16):
    """A random observation history and action chunk in the world frame."""
    T_tool = g.make_pose(g.random_rotation(rng, (n_obs,)), rng.normal(size=(n_obs, 3)))
    T_aff = g.make_pose(g.random_rotation(rng, (n_obs,)), rng.normal(size=(n_obs, 3)))
    T_ee = g.make_pose(g.random_rotation(rng, (n_act,)), rng.normal(size=(n_act, 3)))
    grip_obs = rng.integers(0, 2, n_obs).astype(float)
    grip_act = rng.integers(0, 2, n_act).astype(float)
    progress = np.linspace(0, 1, n_act)
    anchor = rng.normal(size=3) + np.array([0, 0, 3.0])
    return T_tool, T_aff, T_ee, grip_obs, grip_act, progress, anchor


def encode(frame, ep):
    T_tool, T_aff, T_ee, grip_obs, grip_act, progress, anchor = ep
    T_frame = F.frame_pose(frame, T_tool, T_aff, anchor)
    return (
        F.encode_state(frame, T_frame, T_tool, T_aff, grip_obs),
        F.encode_action(T_frame, T_ee, grip_act, progress),
        T_frame,
    )


@pytest.mark.parametrize("frame", F.FRAMES)
def test_state_and_action_dimensions(frame):
    """Section 5.1: 16-D states for affordance frames, 19-D for baselines, 11-D actions."""
    s, a, _ = encode(frame, random_episode(np.random.default_rng(0)))
    assert s.shape == (3, 16 if frame in F.AFFORDANCE_FRAMES else 19)
    assert a.shape == (16, 11)


@pytest.mark.parametrize("frame", F.FRAMES)
def test_action_decode_round_trip(frame):
    """Decoding an encoded action in its frame gives back the world end-effector target."""
    ep = random_episode(np.random.default_rng(1))
    _, a, T_frame = encode(frame, ep)
    T_ee, grip, prog = F.decode_action(T_frame, a)
    np.testing.assert_allclose(T_ee, ep[2], atol=1e-10)
    np.testing.assert_allclose(grip, ep[4])
    np.testing.assert_allclose(prog, ep[5])


@pytest.mark.parametrize("frame", F.FRAMES)
def test_state_decodes_to_tool_pose(frame):
    """The state's tool pose, mapped back through the frame, is the world tool pose."""
    ep = random_episode(np.random.default_rng(2))
    s, _, T_frame = encode(frame, ep)
    T_frame_tool = g.make_pose(g.rotation_from_6d(s[:, 3:9]), s[:, :3])
    np.testing.assert_allclose(T_frame @ T_frame_tool, ep[0], atol=1e-10)


def move_scene(ep, T_new_old):
    """Apply a rigid motion of the whole scene (tool, object, targets, anchor)."""
    T_tool, T_aff, T_ee, grip_obs, grip_act, progress, anchor = ep
    anchor_new = (T_new_old @ np.append(anchor, 1.0))[:3]
    return (T_new_old @ T_tool, T_new_old @ T_aff, T_new_old @ T_ee, grip_obs, grip_act, progress, anchor_new)


@given(seeds, st.tuples(coords, coords, coords))
@settings(max_examples=25)
def test_translation_invariance(seed, shift):
    """Spatial generalisation (Sec. 4.2): translating the scene leaves relative-frame
    states and actions unchanged, while the global frame's change."""
    assume(np.linalg.norm(shift) > 0.05)
    ep = random_episode(np.random.default_rng(seed))
    moved = move_scene(ep, g.make_pose(np.eye(3), np.array(shift)))
    for frame in ("end-effector", "affordance", "oriented", "oriented-alg1", "oriented-yaw"):
        s0, a0, _ = encode(frame, ep)
        s1, a1, _ = encode(frame, moved)
        np.testing.assert_allclose(s1, s0, atol=1e-9, err_msg=frame)
        np.testing.assert_allclose(a1, a0, atol=1e-9, err_msg=frame)
    s0, a0, _ = encode("global", ep)
    s1, a1, _ = encode("global", moved)
    assert not np.allclose(a0, a1) and not np.allclose(s0, s1)


@given(seeds, st.floats(0.2, 2 * np.pi - 0.2), st.tuples(coords, coords, coords))
@settings(max_examples=25)
def test_z_up_frames_invariant_to_rotation_about_vertical(seed, yaw, shift):
    """The z-up oriented frames face their anchor, so turning the whole scene about a
    vertical axis (with any translation) leaves their states and actions unchanged;
    the global frame's change."""
    ep = random_episode(np.random.default_rng(seed))
    moved = move_scene(ep, g.make_pose(g.rot_z(yaw), np.array(shift)))
    for frame in ("oriented", "oriented-yaw"):
        s0, a0, _ = encode(frame, ep)
        s1, a1, _ = encode(frame, moved)
        np.testing.assert_allclose(s1, s0, atol=1e-9, err_msg=frame)
        np.testing.assert_allclose(a1, a0, atol=1e-9, err_msg=frame)
    assert not np.allclose(encode("global", ep)[1], encode("global", moved)[1])


def test_algorithm1_frame_tilts_when_the_scene_turns_about_vertical():
    """Algorithm 1's minimal rotation keeps no axis vertical: with the anchor up and
    behind the affordance, turning the scene about the vertical changes the frame's
    tilt, so a motion straight down in one placement is tilted in the frame at another.
    The z-up ``oriented`` frame keeps z vertical at every placement."""
    p_aff = np.zeros(3)
    tilts = {"oriented-alg1": [], "oriented": []}
    for azimuth in np.deg2rad([0.0, 90.0, 135.0, 170.0]):
        d = np.array([np.cos(azimuth), np.sin(azimuth), 1.0])  # 45 degrees up
        T_aff = g.make_pose(np.eye(3), p_aff)[None]
        for frame in tilts:
            T = F.frame_pose(frame, T_aff, T_aff, p_aff + 0.3 * d / np.linalg.norm(d))
            tilts[frame].append(np.rad2deg(np.arccos(np.clip(T[2, 2], -1, 1))))
    np.testing.assert_allclose(tilts["oriented"], 0.0, atol=1e-9)
    assert tilts["oriented-alg1"][0] == pytest.approx(45.0, abs=0.5)
    assert tilts["oriented-alg1"][-1] > 120.0


def test_oriented_frame_ignores_object_rotation_but_affordance_frame_does_not():
    """The oriented frame's rotation depends only on the anchor, not on the object's yaw."""
    ep = random_episode(np.random.default_rng(3))
    T_tool, T_aff, *rest = ep
    spun = (T_tool, T_aff @ g.make_pose(g.rot_z(1.0), np.zeros(3)), *rest)
    for frame, same in (("oriented", True), ("oriented-alg1", True), ("oriented-yaw", True), ("affordance", False)):
        T0 = F.frame_pose(frame, ep[0], ep[1], ep[6])
        T1 = F.frame_pose(frame, spun[0], spun[1], spun[6])
        assert np.allclose(T0, T1) == same, frame


@pytest.mark.parametrize("frame", ["oriented", "global", "end-effector"])
def test_round_affordance_state_ignores_its_turn_and_keeps_its_tilt(frame):
    """A round affordance's state is the same whatever its turn about its own z-axis
    (a cup rim's handle), differs from the turned state without the option, and
    still changes when the affordance tilts."""
    T_tool, T_aff, *rest = random_episode(np.random.default_rng(5))
    anchor = rest[-1]
    turned = T_aff @ g.make_pose(g.rot_z(1.3), np.zeros(3))
    tilted = T_aff @ g.make_pose(g.axis_angle(np.array([1.0, 0.0, 0.0]), 0.4), np.zeros(3))

    def state(T_a, round_afford):
        T_frame = F.frame_pose(frame, T_tool, T_a, anchor)
        return F.encode_state(frame, T_frame, T_tool, T_a, rest[1][:3], round_afford=round_afford)

    np.testing.assert_allclose(state(turned, True), state(T_aff, True), atol=1e-9)
    assert not np.allclose(state(turned, False), state(T_aff, False))
    assert not np.allclose(state(tilted, True), state(T_aff, True))
    np.testing.assert_allclose(state(T_aff, True)[..., F.S.TOOL_POSITION], state(T_aff, False)[..., F.S.TOOL_POSITION])


@pytest.mark.parametrize("frame", ["oriented", "affordance"])
def test_held_frame_sees_a_lift_that_a_following_frame_cannot(frame):
    """A handle that rides up in the hand (the spoon's): in a frame that follows it the tool's
    state is the same before and after the lift; a frame held where the handle stood at the
    start sees the tool rise by the lift, and is the following frame at the start."""
    T_tool, T_aff, *rest = random_episode(np.random.default_rng(6))
    anchor, grip = rest[-1], rest[1][:3]
    T_aff = np.repeat(T_aff[:1], 3, axis=0)  # an affordance that stands still over the history
    T_tool = T_aff @ g.make_pose(np.eye(3), np.array([0.0, 0.0, 0.015]))  # the tool holds it 1.5 cm above
    lift = g.make_pose(np.eye(3), np.array([0.0, 0.0, 0.07]))
    start = T_aff[0]

    def state(T_t, T_a, T_start):
        T_frame = F.frame_pose(frame, T_t, T_a, anchor, T_world_afford_start=T_start)
        return F.encode_state(frame, T_frame, T_t, T_a, grip)

    np.testing.assert_allclose(state(T_tool, T_aff, start), state(T_tool, T_aff, None), atol=1e-12)
    np.testing.assert_allclose(state(lift @ T_tool, lift @ T_aff, None), state(T_tool, T_aff, None), atol=1e-9)
    rise = (state(lift @ T_tool, lift @ T_aff, start) - state(T_tool, T_aff, start))[..., F.S.TOOL_POSITION]
    if frame == "oriented":  # z up: the lift is the state's own z
        np.testing.assert_allclose(rise, np.broadcast_to([0.0, 0.0, 0.07], rise.shape), atol=1e-9)
    assert np.allclose(np.linalg.norm(rise, axis=-1), 0.07)
    with pytest.raises(ValueError, match=r"T_world_afford_start must be \(4, 4\)"):
        F.frame_pose(frame, T_tool, T_aff, anchor, T_world_afford_start=T_aff)


@given(seeds)
def test_untwisted_keeps_the_z_axis_and_is_upright_identity(seed):
    rng = np.random.default_rng(seed)
    R = g.random_rotation(rng, (4,))
    U = F.untwisted(R)
    np.testing.assert_allclose(U[..., :, 2], R[..., :, 2], atol=1e-12)
    np.testing.assert_allclose(np.swapaxes(U, -1, -2) @ U, np.broadcast_to(np.eye(3), U.shape), atol=1e-9)
    np.testing.assert_allclose(np.linalg.det(U), 1.0, atol=1e-9)
    np.testing.assert_allclose(F.untwisted(g.rot_z(rng.uniform(-np.pi, np.pi))), np.eye(3), atol=1e-12)
    lying = g.axis_angle(np.array([0.0, 1.0, 0.0]), np.pi / 2) @ g.rot_z(0.7)  # z along the frame's x
    assert np.all(np.isfinite(F.untwisted(lying)))


def scale_rotation(T, k):
    T = T.copy()
    T[..., :3, :3] *= k
    return T


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda ep: (ep[0] * np.nan, *ep[1:]), "T_world_tool contains NaN"),
        (lambda ep: (ep[0], scale_rotation(ep[1], 2.0), *ep[2:]), "T_world_afford.*not orthonormal"),
        (lambda ep: (ep[0][..., :3, :], *ep[1:]), r"shape \(\.\.\., 4, 4\)"),
        (lambda ep: (*ep[:6], ep[1][0, :3, 3]), "coincide"),
    ],
)
def test_bad_inputs_raise_clear_errors(mutate, match):
    ep = mutate(random_episode(np.random.default_rng(4)))
    with pytest.raises(ValueError, match=match):
        encode("oriented-alg1", ep)


def test_z_up_frame_without_a_heading_is_named():
    ep = random_episode(np.random.default_rng(4))
    above = ep[1][0, :3, 3] + np.array([0.0, 0.0, 0.2])
    with pytest.raises(ValueError, match="directly above or below the affordance"):
        encode("oriented", (*ep[:6], above))


def test_unknown_frame_is_named():
    with pytest.raises(ValueError, match="unknown frame 'camera'"):
        F.state_dim("camera")


def test_action_with_wrong_width_raises():
    with pytest.raises(ValueError, match=r"action must have shape \(\.\.\., 11\)"):
        F.decode_action(np.eye(4), np.zeros((16, 10)))


def test_state_and_action_layouts_tile_their_vectors():
    """Every entry of a state / action has exactly one name, and encoding puts each quantity there."""
    from acpl.frames import ACTION_DIM, ActionLayout, StateLayout

    def cover(parts, n):
        hits = np.zeros(n, int)
        for p in parts:
            hits[np.arange(n)[p]] += 1
        return hits

    S, A = StateLayout, ActionLayout
    assert (cover([S.TOOL_POSITION, S.TOOL_ROTATION, S.AFFORD_ROTATION, S.GRIPPER, S.AFFORD_POSITION], 19) == 1).all()
    assert (cover([A.POSITION, A.ROTATION, A.GRIPPER, A.PROGRESS], ACTION_DIM) == 1).all()
    T_tool = g.make_pose(g.rot_z(0.3), [0.4, 0.1, 0.2])[None]
    T_aff = g.make_pose(g.rot_z(-0.2), [0.6, -0.1, 0.05])[None]
    s = F.encode_state("global", np.eye(4), T_tool, T_aff, np.array([1.0]))[0]
    np.testing.assert_allclose(s[S.TOOL_POSITION], [0.4, 0.1, 0.2])
    np.testing.assert_allclose(s[S.AFFORD_POSITION], [0.6, -0.1, 0.05])
    assert s[S.GRIPPER] == 1.0
    a = F.encode_action(np.eye(4), T_tool, np.array([1.0]), np.array([0.25]))[0]
    assert (a[A.GRIPPER], a[A.PROGRESS]) == (1.0, 0.25)


@settings(max_examples=25, deadline=None)
@given(seeds)
def test_a_held_sites_targets_turn_back_into_the_hands(seed):
    """ee_targets inverts site_targets for one grasp per chunk, and the site lands where the
    hand's target puts it: T_world_ee @ T_tool_site."""
    rng = np.random.default_rng(seed)
    T_world_ee = np.stack([g.make_pose(g.rotation_from_6d(rng.normal(size=6)), rng.normal(size=3)) for _ in range(4)])
    T_tool_site = g.make_pose(g.rotation_from_6d(rng.normal(size=6)), rng.normal(size=3) * 0.2)
    T_world_site = F.site_targets(T_world_ee[None], T_tool_site[None])[0]
    np.testing.assert_allclose(T_world_site[2], T_world_ee[2] @ T_tool_site, atol=1e-12)
    np.testing.assert_allclose(F.ee_targets(T_world_site[None], T_tool_site[None])[0], T_world_ee, atol=1e-9)


def reflect_scene(ep, normal_yaw: float, through: np.ndarray):
    """The scene seen in a mirror through the vertical plane at ``through`` whose normal points at
    ``normal_yaw``: every point p -> W p, every pose T -> W T M (M = diag(1, -1, 1, 1), so a pose
    stays right-handed: a body symmetric about its own x-z plane, mirrored)."""
    n = np.array([np.cos(normal_yaw), np.sin(normal_yaw), 0.0])
    W = np.eye(4)
    W[:3, :3] -= 2.0 * np.outer(n, n)
    W[:3, 3] = 2.0 * n * (n @ through)
    M = np.diag([1.0, -1.0, 1.0, 1.0])
    T_tool, T_aff, T_ee, grip_obs, grip_act, progress, anchor = ep
    return (W @ T_tool @ M, W @ T_aff @ M, W @ T_ee @ M, grip_obs, grip_act, progress, (W @ np.append(anchor, 1.0))[:3])


@given(seeds, st.floats(0.0, 2 * np.pi), st.tuples(coords, coords, coords))
@settings(max_examples=25)
def test_mirrored_states_are_the_mirrored_scenes(seed, normal_yaw, through):
    """PolicyConfig.mirror's premise: in a z-up frame facing its anchor, the states and actions of a
    scene reflected through any vertical plane are the recorded ones with y -> -y (F.mirrored),
    because the frame the reflected scene builds is the reflection of the recorded one."""
    ep = random_episode(np.random.default_rng(seed))
    seen = reflect_scene(ep, normal_yaw, np.array(through))
    for frame in F.MIRROR_FRAMES:
        s0, a0, _ = encode(frame, ep)
        s1, a1, _ = encode(frame, seen)
        np.testing.assert_allclose(s1, F.mirrored(s0, "state", frame), atol=1e-9, err_msg=frame)
        np.testing.assert_allclose(a1, F.mirrored(a0, "action", frame), atol=1e-9, err_msg=frame)
        assert not np.allclose(s1, s0)  # the reflection is not the identity on these states
    # Algorithm 1's frame turns the world's x-axis onto its anchor by the least rotation, which a
    # mirror through a plane that does not hold that axis does not carry along: no mirror frame
    s0, _, _ = encode("oriented-alg1", ep)
    with pytest.raises(InputError, match="oriented-alg1.*mirror only in oriented, oriented-yaw"):
        F.mirrored(s0, "state", "oriented-alg1")


def test_mirrored_twice_is_the_identity_and_keeps_gripper_progress_clock_and_held_site():
    rng = np.random.default_rng(5)
    R = g.random_rotation(rng, (4,))
    states = np.concatenate([rng.normal(size=(4, 3)), g.rotation_to_6d(R), g.rotation_to_6d(R[::-1]),
                             rng.integers(0, 2, (4, 1)), rng.normal(size=(4, 3)), g.rotation_to_6d(np.roll(R, 1, axis=0)),
                             rng.normal(size=(4, 1))], axis=1)
    m = F.mirrored(states, "state", "oriented", held=True)
    np.testing.assert_allclose(F.mirrored(m, "state", "oriented", held=True), states)
    np.testing.assert_array_equal(m[:, F.StateLayout.GRIPPER], states[:, F.StateLayout.GRIPPER])
    np.testing.assert_array_equal(m[:, F.StateLayout.CLOCK], states[:, F.StateLayout.CLOCK])
    h = F.held_offset("oriented")
    M = np.diag([1.0, -1.0, 1.0])
    np.testing.assert_allclose(g.rotation_from_6d(m[:, h + 3:h + 9]), M @ g.rotation_from_6d(states[:, h + 3:h + 9]) @ M,
                               atol=1e-12)
    np.testing.assert_allclose(m[:, h:h + 3], states[:, h:h + 3] * [1, -1, 1])
    actions = np.concatenate([rng.normal(size=(4, 3)), g.rotation_to_6d(R), rng.uniform(size=(4, 2))], axis=1)
    ma = F.mirrored(actions, "action", "oriented")
    np.testing.assert_array_equal(ma[:, 9:], actions[:, 9:])
    np.testing.assert_allclose(F.mirrored(ma, "action", "oriented"), actions)
    with pytest.raises(InputError, match="kind 'state' or 'action', got 'chunk'"):
        F.mirrored(actions, "chunk", "oriented")
    with pytest.raises(InputError, match="frame 'global' has no vertical x-z plane"):
        F.mirrored(actions, "action", "global")
