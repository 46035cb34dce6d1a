"""Diffusion policy: network shapes, learning, checkpoints, resuming, bad datasets."""

import json
import os
from dataclasses import replace

import numpy as np
import pytest
import torch

from acpl import frames as F
from acpl.backend import onnx_available, resolve as resolve_backend
from acpl.data import DatasetError, write_store
from acpl.errors import InputError
from acpl.geometry import make_pose, rot_z
from acpl.policy import PolicyConfig, load, train
from acpl.unet import ConditionalUnet1D
from safetensors.torch import load_file

# plateau_restarts 0: a tiny run never leaves the plateau, and the restart tests ask for one themselves
TINY = dict(down_dims=(16, 32), step_embed_dim=16, groups=4, batch_size=32, warmup_steps=10,
            noise_copies=1, save_every=20, plateau_restarts=0)


def synthetic_episode(seed: int, T: int = 30) -> dict:
    """A straight reach from the tool's start to a cup-like affordance frame."""
    rng = np.random.default_rng(seed)
    p_aff = np.array([0.5, 0.0, 0.05]) + rng.uniform(-0.01, 0.01, 3)
    R_down = np.diag([1.0, -1.0, -1.0])
    p0 = np.array([0.35, 0.0, 0.25])
    s = np.linspace(0, 1, T)[:, None]
    p = (1 - s) * p0 + s * p_aff
    T_tool = make_pose(np.broadcast_to(R_down, (T, 3, 3)), p)
    T_aff = np.broadcast_to(make_pose(rot_z(rng.uniform(-1, 1)), p_aff), (T, 4, 4)).copy()
    cmd = np.concatenate([T_tool[1:], T_tool[-1:]])
    grip = (s[:, 0] > 0.8).astype(float)
    return {"T_world_tool": T_tool, "T_world_afford": T_aff, "T_world_cmd": cmd, "gripper": grip,
            "gripper_cmd": grip, "progress": s[:, 0],
            "attrs": {"task": "synthetic", "seed": seed, "success": True,
                      "p_world_tool_start": p0.tolist(), "p_world_reference": [0.0, 0.0, 0.0]}}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("data") / "synthetic")
    write_store(path, [synthetic_episode(i) for i in range(4)], {"task": "synthetic"})
    return path


@pytest.mark.parametrize("down_dims", [(16, 32), (32, 64, 128)])
def test_unet_output_shape_matches_action_chunk(down_dims):
    net = ConditionalUnet1D(11, 48, down_dims, 16, groups=4)
    x = torch.randn(5, 16, 11)
    out = net(x, torch.randint(0, 50, (5,)), torch.randn(5, 48))
    assert out.shape == (5, 16, 11)


def test_policy_overfits_tiny_dataset(dataset, tmp_path):
    """Training lowers the denoising loss by at least 2x on a tiny dataset (300 steps)."""
    cfg = PolicyConfig(frame="oriented", steps=300, lr=2e-3, **{**TINY, "down_dims": (32, 64), "batch_size": 64})
    hist = train(dataset, cfg, str(tmp_path / "ck"), progress=False)
    first, last = np.mean(hist["train_loss"][:2]), np.mean(hist["train_loss"][-3:])
    assert last < first / 2, (first, last)


def test_save_load_gives_identical_actions(dataset, tmp_path):
    out = str(tmp_path / "ck")
    cfg = PolicyConfig(frame="global", steps=20, **TINY)
    train(dataset, cfg, out, progress=False)
    a, b = load(out), load(out)
    states = np.random.default_rng(0).normal(size=(3, a.state_dim))
    np.testing.assert_array_equal(a.predict(states, seed=4), b.predict(states, seed=4))
    assert a.predict(states, seed=4).shape == (16, 11)
    with open(os.path.join(out, "config.json")) as f:
        meta = json.load(f)
    assert meta["task"] == "synthetic" and 0.8 <= meta["progress_threshold"] <= 0.94


@pytest.mark.parametrize("key, attr", [("round_afford", "afford_round"), ("hold_frame", "afford_grasped"),
                                       ("mirror", "mirror_symmetric")])
@pytest.mark.parametrize("declared, asked, stored", [(True, None, True), (False, None, False), (None, None, False),
                                                     (True, False, False)])
def test_checkpoint_stores_the_recordings_declaration(tmp_path, key, attr, declared, asked, stored):
    """A declared setting of None takes the episodes' attribute (absent: false); an explicit choice wins."""
    eps = [synthetic_episode(i) for i in range(2)]
    for ep in eps:
        if declared is not None:
            ep["attrs"][attr] = declared
    path = str(tmp_path / "data")
    write_store(path, eps, {"task": "synthetic"})
    out = str(tmp_path / "ck")
    train(path, PolicyConfig(frame="oriented", steps=2, **{key: asked}, **TINY), out, progress=False)
    assert getattr(load(out).cfg, key) is stored
    with open(os.path.join(out, "config.json")) as f:
        assert json.load(f)["policy"][key] is stored


def test_a_declared_mirror_is_left_out_of_frames_that_cannot_show_it(tmp_path):
    """mirror None follows mirror_symmetric in a mirror frame and is false in any other, so one recording
    trains every frame of Table 1; asked for outright in such a frame, it is an error (above)."""
    from acpl.data import load_store
    from acpl.policy import resolve_config

    eps = [synthetic_episode(i) for i in range(2)]
    for ep in eps:
        ep["attrs"]["mirror_symmetric"] = True
    path = str(tmp_path / "data")
    write_store(path, eps, {"task": "synthetic"})
    eps = load_store(path)
    assert resolve_config(PolicyConfig(frame="oriented"), eps).mirror is True
    assert resolve_config(PolicyConfig(frame="oriented-yaw"), eps).mirror is True
    for frame in ("global", "end-effector", "affordance", "oriented-alg1"):
        assert resolve_config(PolicyConfig(frame=frame), eps).mirror is False, frame


def test_episodes_that_disagree_on_roundness_are_refused(tmp_path):
    eps = [synthetic_episode(i) for i in range(2)]
    eps[0]["attrs"]["afford_round"], eps[1]["attrs"]["afford_round"] = True, False
    path = str(tmp_path / "data")
    write_store(path, eps, {"task": "synthetic"})
    with pytest.raises(DatasetError, match="disagree on afford_round"):
        train(path, PolicyConfig(frame="oriented", steps=2, **TINY), str(tmp_path / "ck"), progress=False)


def test_resumed_run_continues_from_saved_step(dataset, tmp_path):
    out = str(tmp_path / "ck")
    cfg = PolicyConfig(frame="affordance", steps=40, **TINY)
    short = PolicyConfig(frame="affordance", steps=40, **TINY)
    # Simulate a crash after the first save (step 20) by training a run that stops there.
    import acpl.policy as P

    calls = {"n": 0}
    real = P._save_train_state

    def crash_after_first_save(*a, **k):
        real(*a, **k)
        calls["n"] += 1
        raise KeyboardInterrupt

    P._save_train_state = crash_after_first_save
    try:
        with pytest.raises(KeyboardInterrupt):
            train(dataset, cfg, out, progress=False)
    finally:
        P._save_train_state = real
    with open(os.path.join(out, "train_state.json")) as f:
        assert json.load(f)["step"] == 20
    # the snapshot that lets it resume is not a finished policy: refused, unless asked for by name
    with pytest.raises(InputError, match="training stopped at step 20 of 40"):
        load(out)
    assert load(out, unfinished=True).cfg.steps == 40
    hist = train(dataset, short, out, progress=False)
    assert load(out).cfg.steps == 40  # finished: it loads
    assert hist["step"][0] == 0 and hist["step"][-1] == 39  # history kept, run finished
    assert len([s for s in hist["step"] if s >= 20]) == 1 + 1  # steps 25 and 39 only logged after resume
    assert hist["resumed_at"] == 20
    # exact: the same weights, EMA and optimiser state as a run that was never interrupted
    whole = str(tmp_path / "whole")
    train(dataset, cfg, whole, progress=False)
    a = load_file(os.path.join(out, "train_state.safetensors"))
    b = load_file(os.path.join(whole, "train_state.safetensors"))
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    again = train(dataset, cfg, whole, progress=False)  # a finished run runs nothing
    assert again["resumed_at"] == 40 and again["step"][-1] == 39


def test_bad_datasets_give_clear_errors(tmp_path):
    cfg = PolicyConfig(steps=5, **TINY)
    with pytest.raises(DatasetError, match="no dataset"):
        train(str(tmp_path / "missing"), cfg, str(tmp_path / "o1"), progress=False)
    ep = synthetic_episode(0)
    ep["T_world_tool"] = ep["T_world_tool"][:, :3]  # wrong dimensions
    write_store(str(tmp_path / "bad"), [ep], {})
    with pytest.raises(DatasetError, match=r"T_world_tool has shape \(30, 3, 4\)"):
        train(str(tmp_path / "bad"), cfg, str(tmp_path / "o2"), progress=False)
    os.makedirs(tmp_path / "corrupt" / "episodes.zarr")
    (tmp_path / "corrupt" / "episodes.zarr" / "zarr.json").write_text("{not json")
    with pytest.raises(DatasetError, match="corrupt"):
        train(str(tmp_path / "corrupt"), cfg, str(tmp_path / "o3"), progress=False)


def test_load_rejects_missing_checkpoint(tmp_path):
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load(str(tmp_path))


def test_bounded_state_normaliser_keeps_small_rotation_changes_small():
    """A tool rotation seen only at one value must not turn a 30 degree change into a
    huge normalised input (the OOD failure measured by the coverage table)."""
    from acpl.data import Normaliser
    from acpl.geometry import rotation_to_6d

    rng = np.random.default_rng(0)
    states = np.zeros((200, 16))
    states[:, :3] = rng.normal(scale=0.01, size=(200, 3))
    states[:, 3:9] = rotation_to_6d(rot_z(rng.normal(scale=0.01, size=200)))
    states[:, 9:15] = rotation_to_6d(rot_z(rng.uniform(-1, 1, 200)))
    test = states[:1].copy()
    test[0, 3:9] = rotation_to_6d(rot_z(np.deg2rad(30)))
    minmax = np.abs(Normaliser.fit(states).normalise(test)).max()
    bounded = Normaliser.fit_bounded_state(states).normalise(test)
    assert minmax > 10  # the failure mode
    assert np.abs(bounded).max() <= 1.0 + 1e-9
    np.testing.assert_allclose(Normaliser.fit_bounded_state(states).unnormalise(bounded), test)


def test_training_is_reproducible_for_a_seed(dataset, tmp_path):
    """The same seed and data give the same weights, even after other torch work in the process."""
    cfg = PolicyConfig(frame="oriented", steps=15, **TINY)
    train(dataset, cfg, str(tmp_path / "a"), progress=False)
    torch.randn(100)  # move the global generator on, as an earlier training in `reproduce` would
    train(dataset, cfg, str(tmp_path / "b"), progress=False)
    a, b = load(str(tmp_path / "a")), load(str(tmp_path / "b"))
    for (k, va), vb in zip(a.model.state_dict().items(), b.model.state_dict().values()):
        assert torch.equal(va, vb), k


def test_format_1_checkpoint_reads_its_oriented_frame_as_algorithm_1(dataset, tmp_path):
    """Format 1 called Algorithm 1's frame ``oriented``; reading one keeps its meaning
    (``oriented-alg1``) and its start (home). A new checkpoint records its start mode."""
    ck = str(tmp_path / "ck")
    train(dataset, PolicyConfig(frame="oriented-alg1", steps=2, **TINY), ck, progress=False)
    new = load(ck)
    assert new.cfg.frame == "oriented-alg1" and new.start_mode == "home"  # the synthetic demos record no start
    with open(os.path.join(ck, "config.json")) as f:
        meta = json.load(f)
    assert meta["format"] == "acpl-policy-2" and meta["start_mode"] == "home"
    meta.update(format="acpl-policy-1")
    meta["policy"]["frame"] = "oriented"
    del meta["start_mode"]
    with open(os.path.join(ck, "config.json"), "w") as f:
        json.dump(meta, f)
    old = load(ck)
    assert old.cfg.frame == "oriented-alg1" and old.start_mode == "home"
    zeros = np.zeros((3, new.state_dim))
    np.testing.assert_allclose(old.predict(zeros, seed=1), new.predict(zeros, seed=1))
    meta["format"] = "something-else"
    with open(os.path.join(ck, "config.json"), "w") as f:
        json.dump(meta, f)
    with pytest.raises(ValueError, match="format 'something-else'; readable: acpl-policy-1, acpl-policy-2"):
        load(ck)


def test_checkpoint_keeps_the_arm_of_its_demonstrations(tmp_path):
    """A policy records the arm its episodes ran on and refuses episodes of two arms;
    a checkpoint from before the arm was recorded reads as the kitchen arm."""
    eps = [synthetic_episode(i) for i in range(2)]
    for e in eps:
        e["attrs"]["arm"] = "stiff"
    ck = str(tmp_path / "ck")
    train(eps_store(tmp_path, eps), PolicyConfig(frame="oriented", steps=2, **TINY), ck, progress=False)
    assert load(ck).arm == "stiff"
    with open(os.path.join(ck, "config.json")) as f:
        meta = json.load(f)
    del meta["arm"]
    with open(os.path.join(ck, "config.json"), "w") as f:
        json.dump(meta, f)
    assert load(ck).arm == "kitchen"
    eps[1]["attrs"]["arm"] = "kitchen"
    with pytest.raises(DatasetError, match=r"mix arms \['kitchen', 'stiff'\]"):
        train(eps_store(tmp_path / "mixed", eps), PolicyConfig(frame="oriented", steps=2, **TINY), str(tmp_path / "ck2"),
              progress=False)


def test_training_refuses_mixed_start_modes(tmp_path):
    eps = [synthetic_episode(i) for i in range(2)]
    eps[0]["attrs"]["start_mode"] = "approach"
    eps[1]["attrs"]["start_mode"] = "home"
    with pytest.raises(DatasetError, match=r"mix start modes \['approach', 'home'\]"):
        train(eps_store(tmp_path, eps), PolicyConfig(frame="oriented", steps=2, **TINY), str(tmp_path / "ck"),
              progress=False)


def eps_store(tmp_path, eps) -> str:
    path = str(tmp_path / "store")
    write_store(path, eps, {"task": "synthetic"})
    return path


def test_constant_dimension_decodes_to_its_constant_whatever_the_network_says():
    """A vertical tool in a z-up frame has rotation entries that are 0 in every
    demonstration; a network's error there must not come back as a tilt."""
    from acpl.data import Normaliser
    from acpl.geometry import rotation_from_6d

    rng = np.random.default_rng(0)
    R = np.stack([rot_z(a) @ np.diag([1.0, -1.0, -1.0]) for a in rng.uniform(-1, 1, 50)])
    six = R[:, :, :2].transpose(0, 2, 1).reshape(50, 6)  # columns one after the other
    norm = Normaliser.fit(six)
    constant = (norm.high - norm.low) < 1e-8
    assert constant.tolist() == [False, False, True, False, False, True]  # the two z entries
    y = norm.normalise(six[:1]) + rng.normal(0, 0.3, (1, 6))  # a network off by 0.3 everywhere
    back = norm.unnormalise(y)
    np.testing.assert_array_equal(back[0, constant], six[0, constant])
    R_back = rotation_from_6d(back)[0]
    assert abs(R_back[2, 2] + 1.0) < 1e-12  # still pointing straight down


def test_flow_policy_fits_as_well_as_diffusion_and_refuses_diffusion_samplers(dataset, tmp_path):
    """A rectified-flow policy (sampler "flow") trained as long as a DDPM one lands as
    close to the demonstrated chunks in 1, 2 or 8 Euler steps as DDPM-50 does (normalised
    units), and closer than an untrained network; a diffusion sampler on it is refused."""
    from acpl.data import episode_windows, load_store
    from acpl.policy import DiffusionPolicy, PolicyConfigError

    def chunk_error(policy, **kw):
        errs = [np.abs(policy.action_norm.normalise(policy.predict(s[i], seed=0, **kw))
                       - policy.action_norm.normalise(a[i])).mean() for i in (0, 5, 12)]
        return float(np.mean(errs))

    common = dict(frame="global", steps=300, lr=2e-3, **{**TINY, "down_dims": (32, 64), "batch_size": 64})
    s, a = episode_windows(load_store(dataset)[0], "global", 3, 16, PolicyConfig(**common).clock)
    train(dataset, PolicyConfig(sampler="flow", inference_steps=2, **common), str(tmp_path / "flow"), progress=False)
    train(dataset, PolicyConfig(**common), str(tmp_path / "ddpm"), progress=False)
    flow, ddpm = load(str(tmp_path / "flow")), load(str(tmp_path / "ddpm"))
    assert flow.cfg.objective == "flow" and ddpm.cfg.objective == "diffusion"
    raw = DiffusionPolicy(flow.cfg, flow.state_norm, flow.action_norm)
    reference, untrained = chunk_error(ddpm), chunk_error(raw)
    for k in (1, 2, 8):
        err = chunk_error(flow, steps=k)
        assert err < 1.5 * reference and err < 0.75 * untrained, (k, err, reference, untrained)
    with pytest.raises(PolicyConfigError, match="it samples with flow, not 'ddpm'"):
        flow.predict(s[5], sampler="ddpm")


def test_diffusion_checkpoint_samples_with_ddim_as_well(dataset, tmp_path):
    ck = str(tmp_path / "ck")
    train(dataset, PolicyConfig(frame="global", steps=5, **TINY), ck, progress=False)
    policy = load(ck)
    states = np.zeros((3, policy.state_dim))
    assert policy.predict(states, seed=0, sampler="ddim", steps=2).shape == (16, 11)
    with pytest.raises(ValueError, match="it samples with ddpm, ddim, not 'flow'"):
        policy.predict(states, sampler="flow")


@pytest.mark.parametrize("bad, match", [
    (dict(sampler="euler"), "sampler 'euler' is not one of ddpm, ddim, flow"),
    (dict(lr=0.0), "lr must be positive"),
    (dict(clock="yes"), "clock must be true or false"),
    (dict(progress_label="time"), "progress_label 'time' is not one of linear, done"),
    (dict(frame="tool"), "tool"),
    (dict(state_norm="zscore"), "state_norm must be one of minmax, bounded"),
    (dict(steps=0), "steps must be at least 1, got 0"),
    (dict(n_action_steps=20), r"n_action_steps \(20\) exceeds the horizon \(16\)"),
    (dict(sampler="ddim", inference_steps=80), "ddim takes at most train_timesteps=50 steps"),
    (dict(down_dims=(30, 64)), r"down_dims \(30, 64\) must be non-empty multiples of groups=8"),
    (dict(clock_warp=-0.1), "clock_warp must be a number >= 0, got -0.1"),
    (dict(clock_warp=0.5, clock=False), "clock_warp=0.5 warps the noisy copies' clocks: it needs clock true"),
    (dict(mirror=1), r"mirror must be true, false or null \(the recording.s own\), got 1"),
    (dict(mirror=True, frame="global"), "frame 'global' has none \\(choose one of oriented, oriented-yaw\\)"),
    (dict(tool_site="spout"), "tool_site must be null .* or a site named object/site such as 'teapot/spout', got 'spout'"),
])
def test_policy_config_names_the_bad_setting(bad, match):
    with pytest.raises(ValueError, match=match):
        PolicyConfig(**bad)


def test_mirror_learns_each_window_and_its_reflection(dataset):
    """PolicyConfig.mirror: the clean windows, then the same windows through F.mirrored, before the
    noisy copies; without it the windows are the recorded ones alone."""
    from acpl.policy import training_data

    plain = PolicyConfig(frame="oriented", noise_copies=0, held_site=None, tool_site=None)
    _, _, _, s0, a0 = training_data(dataset, plain)
    _, _, _, s1, a1 = training_data(dataset, replace(plain, mirror=True))
    n = len(s0)
    assert len(s1) == len(a1) == 2 * n
    np.testing.assert_array_equal(s1[:n], s0)
    np.testing.assert_array_equal(s1[n:], F.mirrored(s0, "state", "oriented"))
    np.testing.assert_array_equal(a1[n:], F.mirrored(a0, "action", "oriented"))
    y = F.StateLayout.AFFORD_ROTATION.start + 1  # the affordance's x-axis, sideways in the frame
    assert np.abs(s1[n:, :, y] + s0[:, :, y]).max() < 1e-12 and np.abs(s0[:, :, y]).max() > 1e-2


def test_config_from_an_older_checkpoint_drops_its_thread_count():
    from acpl.policy import PolicyConfigError

    d = PolicyConfig().to_json()
    assert PolicyConfig.from_json({**d, "threads": 2}) == PolicyConfig()
    with pytest.raises(PolicyConfigError, match=r"unknown policy settings \['colour'\]"):
        PolicyConfig.from_json({**d, "colour": "red"})


def test_usable_cores_are_the_affinity_mask_where_there_is_one(monkeypatch):
    """A container limited to 2 of 64 cores: the mask's 2, not os.cpu_count()'s 64; without a mask, cpu_count."""
    from acpl import compute

    monkeypatch.setattr(compute.os, "cpu_count", lambda: 64)
    monkeypatch.setattr(compute.os, "sched_getaffinity", lambda pid: {0, 5}, raising=False)
    assert compute.usable_cores() == 2
    monkeypatch.delattr(compute.os, "sched_getaffinity")
    assert compute.usable_cores() == 64
    monkeypatch.setattr(compute.os, "cpu_count", lambda: None)
    assert compute.usable_cores() == 1


def test_thread_counts_honour_omp_num_threads(monkeypatch):
    from acpl import compute

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.setattr(compute, "usable_cores", lambda: 2)
    assert compute.inference_threads() == 1 and compute.train_threads() == 1
    monkeypatch.setattr(compute, "usable_cores", lambda: 16)
    assert compute.train_threads() == compute.MAX_TRAIN_THREADS
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert compute.inference_threads() == 3 and compute.train_threads() == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "two")
    with pytest.raises(ValueError, match="OMP_NUM_THREADS='two' is not a positive whole number"):
        compute.train_threads()
    with pytest.raises(ValueError, match="threads must be at least 1, got 0"):
        compute.use_threads(0)


@pytest.mark.parametrize("backend", ["jit", "onnx"])
def test_each_backend_samples_as_the_eager_module(dataset, tmp_path, backend, monkeypatch):
    """predict runs a TorchScript trace or an ONNX export for speed (acpl.backend); either must
    give the module's actions, and follow the module's weights when they change in place."""
    if backend == "onnx" and not onnx_available():
        pytest.fail("the onnx extra is part of the dev install (scripts/setup.sh); install it to test this backend")
    ck = str(tmp_path / "ck")
    train(dataset, PolicyConfig(frame="global", steps=5, **TINY), ck, progress=False)
    policy = load(ck)
    monkeypatch.delenv("ACPL_BACKEND", raising=False)
    assert policy.backend == "auto" and policy.network_backend(2) == "onnx"  # the extra is in the dev install
    states = np.random.default_rng(1).normal(size=(2, 3, policy.state_dim))
    for sampler, steps in (("ddpm", None), ("ddim", 3)):
        policy.backend = backend
        fast = policy.predict(states, seed=2, sampler=sampler, steps=steps)
        policy.backend = "eager"
        np.testing.assert_allclose(fast, policy.predict(states, seed=2, sampler=sampler, steps=steps), atol=1e-4)
    policy.backend = backend
    assert policy.network(2) is not policy.model and policy.network_backend(2) == backend
    with torch.no_grad():
        for p in policy.model.parameters():
            p.mul_(0.5)
    halved = policy.predict(states, seed=2)
    policy.backend = "eager"
    np.testing.assert_allclose(halved, policy.predict(states, seed=2), atol=1e-4)


def test_a_backend_that_is_not_one_is_named():
    with pytest.raises(InputError, match="backend 'tensorrt' is not one of auto, onnx, jit, eager"):
        resolve_backend("tensorrt")


def test_no_validation_split_takes_the_threshold_from_the_training_episodes(dataset, tmp_path, monkeypatch):
    """val_fraction 0 trains on every episode, and the progress threshold is measured on them."""
    import acpl.policy as P

    seen = []
    real = P.progress_threshold
    monkeypatch.setattr(P, "progress_threshold", lambda pol, eps: seen.append(len(eps)) or real(pol, eps))
    train(dataset, PolicyConfig(frame="oriented", steps=10, val_fraction=0.0, **TINY), str(tmp_path / "all"),
          progress=False)
    train(dataset, PolicyConfig(frame="oriented", steps=10, val_fraction=0.25, **TINY), str(tmp_path / "val"),
          progress=False)
    assert seen == [4, 1]  # all four episodes, then the one held out of four


def test_cli_eval_refuses_a_task_the_checkpoint_was_not_trained_on(dataset, tmp_path, capsys):
    from acpl.cli import main

    ck = str(tmp_path / "ck")
    train(dataset, PolicyConfig(frame="oriented", steps=5, **TINY), ck, progress=False)
    rc = main(["eval", ck, "--task", "pour-tea", "--episodes", "1", "--out", str(tmp_path / "res")])
    err = capsys.readouterr().err
    assert rc == 2 and "trained on 'synthetic', not 'pour-tea'" in err and "--other-task" in err
    assert not os.path.exists(tmp_path / "res")


def test_distilled_student_jumps_to_the_teachers_sample_in_one_step(dataset, tmp_path):
    """The one-step student reproduces the teacher's 4-step sample from the same noise
    more closely than the teacher's own single step does."""
    from acpl.distil import DistilConfig, distil

    teacher = str(tmp_path / "teacher")
    train(dataset, PolicyConfig(frame="oriented", steps=200, lr=2e-3, sampler="flow", inference_steps=4,
                                **{**TINY, "down_dims": (32, 64)}), teacher, progress=False)
    hist = distil(teacher, dataset, str(tmp_path / "student"), DistilConfig(steps=300, teacher_steps=4, lr=1e-3),
                  progress=False)
    assert hist["distil_loss"][-1] < hist["distil_loss"][0]
    t, s = load(teacher), load(str(tmp_path / "student"))
    assert (s.cfg.sampler, s.cfg.inference_steps) == ("flow", 1) and s.task == t.task
    states = np.stack([synthetic_states(t, dataset, i) for i in range(4)])
    target = t.predict(states, seed=3, steps=4)
    student_err = np.abs(s.predict(states, seed=3) - target).mean()
    teacher_1_err = np.abs(t.predict(states, seed=3, steps=1) - target).mean()
    assert student_err < teacher_1_err, (student_err, teacher_1_err)


def test_distillation_refuses_a_diffusion_teacher(dataset, tmp_path):
    from acpl.distil import distil
    from acpl.policy import PolicyConfigError

    teacher = str(tmp_path / "ddpm")
    train(dataset, PolicyConfig(frame="oriented", steps=2, **TINY), teacher, progress=False)
    with pytest.raises(PolicyConfigError, match="needs a flow teacher"):
        distil(teacher, dataset, str(tmp_path / "student"), progress=False)


def synthetic_states(policy, dataset: str, i: int) -> np.ndarray:
    """The policy's input states at the start of the dataset's episode ``i``."""
    from acpl.data import episode_windows, load_store

    s, _ = episode_windows(load_store(dataset)[i], policy.cfg.frame, policy.cfg.n_obs, policy.cfg.horizon,
                           policy.cfg.clock)
    return s[0]


def test_a_second_training_into_the_same_folder_is_refused_while_the_first_runs(dataset, tmp_path):
    """Two processes writing one checkpoint would mix their runs; the lock dies with its process."""
    import subprocess
    import sys
    import time

    from acpl.errors import InputError
    from acpl.policy import exclusive

    out = str(tmp_path / "ck")
    holder = subprocess.Popen([sys.executable, "-c", "import sys, time; from acpl.policy import exclusive\n"
                               "with exclusive(sys.argv[1]):\n    print('held', flush=True); time.sleep(30)", out],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(InputError, match=r"being trained by another process \(pid \d+\)"):
            train(dataset, PolicyConfig(frame="oriented", steps=2, **TINY), out, progress=False)
        assert not os.path.exists(os.path.join(out, "model.safetensors"))
    finally:
        holder.kill()
        holder.wait()
    time.sleep(0.1)
    with exclusive(out):  # released by the dead process
        pass
    train(dataset, PolicyConfig(frame="oriented", steps=2, **TINY), out, progress=False)
    assert os.path.exists(os.path.join(out, "model.safetensors"))


def test_the_clock_stands_still_past_the_longest_training_episode(dataset, tmp_path):
    """A clocked policy's last state entry is time; beyond what training saw it is held
    at the training maximum, so a late episode gets the last phase, not extrapolation."""
    out = str(tmp_path / "ck")
    train(dataset, PolicyConfig(frame="oriented", steps=5, clock=True, **TINY), out, progress=False)
    policy = load(out)
    states = synthetic_states(policy, dataset, 0)
    assert states.shape == (3, 17) and np.all(states[:, -1] == 0.0)
    longest = (30 - 1) * 0.1  # synthetic episodes are 30 steps at 10 Hz
    assert policy.state_norm.high[-1] == pytest.approx(longest)
    late, latest = states.copy(), states.copy()
    late[:, -1], latest[:, -1] = longest, 1000.0
    np.testing.assert_array_equal(policy.predict(late, seed=1), policy.predict(latest, seed=1))
    assert not np.array_equal(policy.predict(states, seed=1), policy.predict(late, seed=1))
    with pytest.raises(Exception, match="n_obs=3, 17"):
        policy.predict(states[:, :16])


def test_a_checkpoint_from_before_the_clock_loads_without_one():
    cfg = PolicyConfig(frame="oriented", clock=True).to_json()
    del cfg["clock"]
    assert PolicyConfig.from_json(cfg).clock is False


def test_done_label_is_zero_until_the_first_success_then_one(tmp_path):
    """``done`` progress: 0 before the step after which the task first succeeded, 1 from it on,
    even where the predicate lapses later; ``linear`` stays the recorded fraction."""
    from acpl.data import episode_windows, load_store, progress_labels

    ep = synthetic_episode(0, T=10)
    ep["success"] = np.array([0, 0, 0, 0, 1, 1, 0, 1, 1, 1], dtype=float)
    path = str(tmp_path / "s")
    write_store(path, [ep], {})
    (loaded,) = load_store(path)
    np.testing.assert_array_equal(progress_labels(loaded, "done"), [0, 0, 0, 0, 1, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(progress_labels(loaded, "linear"), ep["progress"])
    _, actions = episode_windows(loaded, "oriented", 2, 4, progress_label="done")
    from acpl.frames import ActionLayout

    np.testing.assert_array_equal(actions[2, :, ActionLayout.PROGRESS], [0, 0, 1, 1])  # actions 2..5
    np.testing.assert_array_equal(actions[-1, :, ActionLayout.PROGRESS], [1, 1, 1, 1])  # padded with the last


def test_done_label_needs_a_recorded_success(dataset, tmp_path):
    """A store without per-step success (or one that never succeeds) cannot teach ``done``: the error says why."""
    with pytest.raises(DatasetError, match="no per-step success record"):
        train(dataset, PolicyConfig(frame="oriented", steps=2, progress_label="done", **TINY), str(tmp_path / "a"),
              progress=False)
    ep = synthetic_episode(0)
    ep["success"] = np.zeros(len(ep["progress"]))
    path = str(tmp_path / "never")
    write_store(path, [ep, synthetic_episode(1) | {"success": np.ones(30)}], {})
    with pytest.raises(DatasetError, match="never succeeds"):
        train(path, PolicyConfig(frame="oriented", steps=2, progress_label="done", val_fraction=0.0, **TINY),
              str(tmp_path / "b"), progress=False)
    bad = synthetic_episode(2) | {"success": np.full(30, 0.5)}
    write_store(str(tmp_path / "half"), [bad], {})
    with pytest.raises(DatasetError, match="success must be 0 or 1"):
        from acpl.data import load_store

        load_store(str(tmp_path / "half"))


def test_done_policy_hands_over_at_one_half(tmp_path):
    """A policy trained on ``done`` labels keeps its label kind and the threshold 0.5 (the
    label is 0 or 1), not one measured from predicted progress at episodes' ends.
    (Learning the step takes ~2500 steps of the tiny network: measured in the study, not here.)"""
    eps = []
    for i in range(4):
        ep = synthetic_episode(i)
        ep["success"] = (np.arange(30) >= 24).astype(float)  # the tool arrives: done
        eps.append(ep)
    path = str(tmp_path / "done")
    write_store(path, eps, {})
    ck = str(tmp_path / "ck")
    train(path, PolicyConfig(frame="oriented", steps=10, progress_label="done", **TINY), ck, progress=False)
    pol = load(ck)
    # 0.5 is below the measured rule's floor (0.8): it can only be the done label's level
    assert pol.progress_threshold == 0.5 and pol.cfg.progress_label == "done"


def test_a_run_on_the_plateau_at_half_its_steps_restarts_from_a_new_initialisation(dataset, tmp_path, monkeypatch):
    import acpl.policy as P
    tiny = {**TINY, "save_every": 10}
    plain = PolicyConfig(frame="affordance", steps=20, **tiny)
    h0 = train(dataset, plain, str(tmp_path / "plain"), progress=False)
    assert h0["restarts"] == [] and h0["seed"] == 0
    monkeypatch.setattr(P, "PLATEAU_LOSS", -1.0)  # every run counts as stuck
    cfg = PolicyConfig(frame="affordance", steps=20, **{**tiny, "plateau_restarts": 1})
    h1 = train(dataset, cfg, str(tmp_path / "a"), progress=False)
    assert [(r["seed"], r["step"]) for r in h1["restarts"]] == [(0, 15)]  # checked at 3/4 of the steps, once
    assert h1["seed"] == P.RESTART_SEED_STEP and h1["step"][-1] == 19 and h1["plateau"]
    h2 = train(dataset, cfg, str(tmp_path / "b"), progress=False)
    w = [load_file(str(tmp_path / d / "model.safetensors")) for d in ("plain", "a", "b")]
    assert all(torch.equal(w[1][k], w[2][k]) for k in w[1])  # the restart is deterministic
    assert any(not torch.equal(w[0][k], w[1][k]) for k in w[0])  # and not the first initialisation's run
    assert h2["restarts"] == h1["restarts"]
    with pytest.raises(ValueError, match="plateau_restarts must be a whole number"):
        PolicyConfig(plateau_restarts=-1)


def _holding(seed: int, T: int = 30) -> tuple:
    """synthetic_episode with a spout-like site 20 cm ahead of the tool on a held object that
    turns in the fingers by up to 10 degrees over the episode (recorded as afford/pot/spout)."""
    from acpl.data import make_episode

    d = synthetic_episode(seed, T)
    T_tool_site = np.stack([make_pose(rot_z(a), [0.2, 0.0, 0.03]) for a in np.deg2rad(np.linspace(0, 10, T))])
    d["afford/pot/spout"] = d["T_world_tool"] @ T_tool_site
    arrays = {k: v for k, v in d.items() if k != "attrs"}
    return make_episode(arrays, d["attrs"], "synthetic"), T_tool_site


def test_a_held_sites_windows_show_the_site_and_target_it():
    """tool_site: the state's tool entries are the site's pose in the frame, and each action,
    decoded and taken back through the grasp at its window's last observation, is the
    recorded hand command; a site the recording lacks is named with the ones it has."""
    from dataclasses import replace

    from acpl import frames as F
    from acpl.data import episode_windows, window_indices
    from acpl.geometry import invert_pose

    ep, T_tool_site = _holding(0)
    plain_s, plain_a = episode_windows(ep, "oriented", 2, 4)
    s, a = episode_windows(ep, "oriented", 2, 4, tool_site="pot/spout")
    oi, ai = window_indices(len(ep), 2, 4)
    anchor = np.broadcast_to(ep.anchor("oriented"), (len(ep), 3))
    T_frame = F.frame_pose("oriented", ep.T_world_tool[oi], ep.T_world_afford[oi], anchor)
    T_frame_site = invert_pose(T_frame)[:, None] @ ep.extras["afford/pot/spout"][oi]
    np.testing.assert_allclose(s[..., F.StateLayout.TOOL_POSITION], T_frame_site[..., :3, 3], atol=1e-9)
    np.testing.assert_allclose(s[..., 9:], plain_s[..., 9:], atol=1e-12)  # the affordance and gripper as before
    T_world_site, _, _ = F.decode_action(T_frame, a)
    np.testing.assert_allclose(F.ee_targets(T_world_site, T_tool_site[oi[:, -1]]), ep.T_world_cmd[ai], atol=1e-9)
    assert np.abs(a[..., :3] - plain_a[..., :3]).max() > 0.1  # the targets are the site's, 20 cm ahead
    with pytest.raises(DatasetError, match=r"no recorded site 'pot/lid' \(tool_site\); its recorded sites: pot/spout"):
        episode_windows(ep, "oriented", 2, 4, tool_site="pot/lid")
    with pytest.raises(DatasetError, match="no recorded site 'pot/spout' .* its recorded sites: none"):
        episode_windows(replace(ep, extras={}), "oriented", 2, 4, tool_site="pot/spout")


def test_a_warped_clock_scales_each_noisy_windows_history_by_one_factor():
    """augment's clock_warp: the clean states stay as they are, every noisy copy's clock is
    its window's clock times one factor in [1 / (1 + w), 1 + w], the factors spread over that
    range, and the poses are noised as without it."""
    from acpl.data import augment

    rng = np.random.default_rng(0)
    states = np.concatenate([rng.normal(size=(200, 3, 16)), np.arange(1.0, 4.0)[None, :, None] * np.ones((200, 3, 1))],
                            axis=-1)
    plain = augment(states, 3, 0.01, np.random.default_rng(1))
    warped = augment(states, 3, 0.01, np.random.default_rng(1), clock_warp=0.5)
    np.testing.assert_array_equal(warped[:200], states)
    np.testing.assert_array_equal(warped[..., :15], plain[..., :15])  # the same pose noise
    factors = warped[200:, :, -1] / states[None, :, :, -1].repeat(3, 0).reshape(-1, 3)
    np.testing.assert_allclose(factors, factors[:, :1].repeat(3, 1), rtol=1e-12)  # one factor a history
    assert factors.min() >= 1 / 1.5 - 1e-12 and factors.max() <= 1.5 + 1e-12
    assert factors.min() < 0.75 and factors.max() > 1.35


def test_a_held_sites_windows_show_it_beside_the_hand():
    """held_site: the states gain the site's position and 6-D rotation in the frame after the
    tool, affordance and gripper (before the clock), the rest and the actions as without it;
    a policy config with it sees that many more entries."""
    from acpl import frames as F
    from acpl.data import episode_windows, window_indices
    from acpl.geometry import invert_pose, rotation_to_6d
    from acpl.policy import state_dim

    ep, _ = _holding(1)
    plain_s, plain_a = episode_windows(ep, "oriented", 2, 4, clock=True)
    s, a = episode_windows(ep, "oriented", 2, 4, clock=True, held_site="pot/spout")
    assert s.shape[-1] == plain_s.shape[-1] + F.StateLayout.HELD_DIM
    k = F.held_offset("oriented")
    np.testing.assert_allclose(s[..., :k], plain_s[..., :k], atol=1e-12)
    np.testing.assert_allclose(s[..., F.StateLayout.CLOCK], plain_s[..., F.StateLayout.CLOCK], atol=1e-12)
    np.testing.assert_allclose(a, plain_a, atol=1e-12)  # the actions stay the hand's
    oi, _ = window_indices(len(ep), 2, 4)
    anchor = np.broadcast_to(ep.anchor("oriented"), (len(ep), 3))
    T_frame = F.frame_pose("oriented", ep.T_world_tool[oi], ep.T_world_afford[oi], anchor)
    T_frame_site = invert_pose(T_frame)[:, None] @ ep.extras["afford/pot/spout"][oi]
    np.testing.assert_allclose(s[..., k:k + 3], T_frame_site[..., :3, 3], atol=1e-9)
    np.testing.assert_allclose(s[..., k + 3:k + 9], rotation_to_6d(T_frame_site[..., :3, :3]), atol=1e-9)
    assert state_dim(PolicyConfig(held_site="pot/spout", tool_site=None)) == state_dim(PolicyConfig(held_site=None, tool_site=None)) + F.StateLayout.HELD_DIM
    with pytest.raises(DatasetError, match=r"no recorded site 'pot/lid' \(held_site\)"):
        episode_windows(ep, "oriented", 2, 4, held_site="pot/lid")
    with pytest.raises(ValueError, match="held_site must be null .* got 'spout'"):
        PolicyConfig(held_site="spout")
