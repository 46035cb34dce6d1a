"""Closed loop, safety filter, intervals and the report writer."""

import os

import numpy as np
import pytest

from acpl.collect import record_episode
from acpl.data import load_store, write_store
from acpl.evaluate import sign_test, summarise, wilson_interval
from acpl.geometry import make_pose, rot_z
from acpl.report import write_report
from acpl.reproduce import PAPER_TABLE1, Plan
from acpl.runtime import ReplayPolicy, SafetyFilter, run_policy
from acpl.sim.env import TeaEnv


def test_replayed_demonstration_succeeds_through_the_loop(tmp_path):
    """The runtime loop (frame -> decode -> safety -> IK -> physics) carries a recorded
    demonstration to success when the 'policy' replays its commands."""
    env = TeaEnv("place-cup-on-saucer", "train")
    ep = record_episode(env, seed=11)
    assert ep["attrs"]["success"]
    write_store(str(tmp_path / "d"), [ep], {})
    episode = load_store(str(tmp_path / "d"))[0]
    r = run_policy(env, ReplayPolicy(episode), seed=11)
    assert r.outcome.success, r.outcome
    assert r.chunks >= 2  # receding horizon: more than one prediction


def test_safety_filter_limits_motion_and_workspace():
    f = SafetyFilter(max_step=0.02, max_turn=np.deg2rad(10))
    prev = make_pose(np.eye(3), [0.4, 0.0, 0.2])
    far = make_pose(rot_z(1.0), [0.9, 0.0, 0.2])
    T, g = f(far, prev, 0.7)
    assert np.linalg.norm(T[:3, 3] - prev[:3, 3]) <= 0.02 + 1e-9
    assert g == 1.0 and f(far, prev, 0.49)[1] == 0.0
    yaw = np.arctan2(T[1, 0], T[0, 0])
    assert abs(yaw) <= np.deg2rad(10) + 1e-9
    below = make_pose(np.eye(3), [0.4, 0.0, -0.5])
    T, _ = SafetyFilter(max_step=10.0)(below, prev, 0.0)
    assert T[2, 3] == pytest.approx(f.low[2])


def test_wilson_interval_known_values():
    lo, hi = wilson_interval(9, 11)
    assert lo == pytest.approx(0.5230, abs=1e-3) and hi == pytest.approx(0.9486, abs=1e-3)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0  # exactly: a plot's error bar refuses a bound below the rate
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_sign_test_known_values():
    assert sign_test(0, 0) == 1.0  # no discordant pair: no evidence either way
    assert sign_test(5, 0) == pytest.approx(0.0625)  # 2 * 0.5**5
    assert sign_test(3, 13) == pytest.approx(sign_test(13, 3)) == pytest.approx(0.02127, abs=1e-4)
    assert sign_test(4, 4) == 1.0
    with pytest.raises(ValueError, match="must be >= 0"):
        sign_test(-1, 2)


def test_summary_counts_failure_classes():
    rows = [{"seed": i, "success": i < 2, "failure": None if i < 2 else ("joint_limit" if i == 2 else "out_of_distribution"),
             "steps": 5} for i in range(5)]
    s = summarise(rows)
    assert s["success_rate"] == 0.4
    assert s["failures"] == {"joint_limit": 1, "out_of_distribution": 2, "tracking_error": 0}


def test_report_writer_on_tiny_run(tmp_path):
    env = TeaEnv("place-cup-on-saucer", "train")
    write_store(str(tmp_path / "data" / "place-cup-on-saucer"), [record_episode(env, seed=2)], {})
    rows = []
    for frame, rate in (("oriented", 1.0), ("global", 0.5)):
        for split in ("ind", "ood"):
            s = summarise([{"seed": 0, "success": True, "failure": None, "steps": 1},
                           {"seed": 1, "success": rate == 1.0, "failure": None if rate == 1.0 else "joint_limit", "steps": 1}])
            rows.append({"task": "place-cup-on-saucer", "frame": frame, "split": split, **s,
                         "backend": "onnx" if frame == "oriented" else None})
    plan = Plan(("place-cup-on-saucer",), ("oriented", "global"), 1, 2, 1)
    write_report(str(tmp_path), rows, plan, PAPER_TABLE1, 1.0, {"x": 1.0})
    md = (tmp_path / "report.md").read_text()
    assert "Policy networks ran on: onnx, not recorded (acpl.backend)." in md
    assert "| place-cup-on-saucer | global | 50% [9%, 91%] (n=2)" in md
    assert "| place-cup-on-saucer | oriented | 100%" in md and "| 9% | 0% |" in md
    for png in ("fig8_failures.png", "fig3_place-cup-on-saucer.png"):
        assert os.path.getsize(tmp_path / png) > 1000


def test_report_draws_fig6b_from_demo_sweep_rows(tmp_path):
    """Fig. 6b: the report plots success against the number of demonstrations and tables it."""
    rows = [{"task": "rotate-grasp-cup", "frame": f, "demos": n, "split": s, "episodes": 10,
             "success_rate": k / 10, **dict(zip(("ci_low", "ci_high"), wilson_interval(k, 10)))}
            for f, base in (("oriented-yaw", 3), ("global", 1)) for n in (1, 3, 10)
            for s, k in (("ind", min(10, base * n)), ("ood", min(10, base)))]
    summary = summarise([{"seed": 0, "success": True, "failure": None, "steps": 1}])
    table = [{"task": "rotate-grasp-cup", "frame": "global", "split": "ind", **summary}]
    plan = Plan(("rotate-grasp-cup",), ("global",), 1, 1, 1, demo_counts=(1, 3, 10))
    write_report(str(tmp_path), table, plan, PAPER_TABLE1, 1.0, {}, rows)
    md = (tmp_path / "report.md").read_text()
    assert "| oriented-yaw | 3 | 90% | 30% |" in md and "| global | 10 | 100% | 10% |" in md
    assert os.path.getsize(tmp_path / "fig6b_demos.png") > 1000


def test_report_has_table2_beside_the_paper(tmp_path):
    from acpl.reproduce import PAPER_TABLE2

    chain_rows = [{"composition": "cup-rearrangement", "frame": f, "split": s, "state_dim": d, "hold": h, "delay": dl,
                   "margin": m, "repose": rp, "episodes": 10,
                   "success_rate": k / 10, **dict(zip(("ci_low", "ci_high"), wilson_interval(k, 10))),
                   "failures": {}, "reach_rate": {}, "done_rate": {"rotate-grasp-cup": k / 10, "place-cup-on-saucer": 0.0}}
                  for f, d, h, dl, m, rp, ks in (("oriented", 16, 8, 16, 0.05, True, (8, 7)),
                                                 ("global", 19, 1, 0, 0.0, False, (4, 0)))
                  for s, k in zip(("ind", "ood"), ks)]
    summary = summarise([{"seed": 0, "success": True, "failure": None, "steps": 1}])
    table = [{"task": "rotate-grasp-cup", "frame": "global", "split": "ind", **summary}]
    plan = Plan(("rotate-grasp-cup",), ("global",), 1, 1, 1)
    write_report(str(tmp_path), table, plan, PAPER_TABLE1, 1.0, {}, chain_rows=chain_rows, paper2=PAPER_TABLE2)
    md = (tmp_path / "report.md").read_text()
    assert "## Table 2" in md
    assert "| cup-rearrangement | oriented | 16 | 8 +16, margin 0.05, repose | 80% [49%, 94%] (n=10) | 70%" in md
    assert "| cup-rearrangement | global | 19 | 1 | 40%" in md and "| 36% | 0% |" in md


def test_table2_hands_over_by_the_default_hold_and_the_paper_setting_by_the_papers_rule(tmp_path, monkeypatch):
    """Table 2 chains every frame with the default hold, delay, margin, repose and lift and the paper's setting
    with the paper's rule; a stored cell measured with another rule is measured again, not reused."""
    import json

    import acpl.reproduce as R
    from acpl.chain import (DEFAULT_DELAY, DEFAULT_HOLD, DEFAULT_LIFT, DEFAULT_MARGIN, DEFAULT_REPOSE, PAPER_DELAY,
                            PAPER_HOLD, PAPER_LIFT, PAPER_MARGIN, PAPER_REPOSE)
    from acpl.jsonio import write_json

    def cell(rule):
        hold, delay, margin, repose, lift = rule
        return {"handover": {"rule": "progress", "hold": hold, "delay": delay, "margin": margin, "repose": repose,
                             "lift": lift},
                "episodes": 1, "success_rate": 1.0, "ci_low": 0.2, "ci_high": 1.0, "failures": {}, "reach_rate": {},
                "done_rate": {}}

    default = (DEFAULT_HOLD, DEFAULT_DELAY, DEFAULT_MARGIN, DEFAULT_REPOSE, DEFAULT_LIFT)
    paper = (PAPER_HOLD, PAPER_DELAY, PAPER_MARGIN, PAPER_REPOSE, PAPER_LIFT)
    comp = tmp_path / "results/compositions/cup-rearrangement"
    write_json(str(comp / "oriented/ind.json"), cell((DEFAULT_HOLD, DEFAULT_DELAY, 0.0, DEFAULT_REPOSE, DEFAULT_LIFT)))
    before_repose = cell(default)
    del before_repose["handover"]["repose"]  # written before the repose existed: measured without it, the default
    write_json(str(comp / "oriented/ood.json"), before_repose)
    paper_cell = cell(paper)
    del paper_cell["handover"]["margin"], paper_cell["handover"]["repose"], paper_cell["handover"]["lift"]  # not stored then
    write_json(str(comp / "paper/ind.json"), paper_cell)
    ran = []

    def fake_run_jobs(jobs, *a, **kw):
        for job in jobs:
            ran.append((job[3], job[4], job[-1]))
            write_json(job[6], cell(job[-1]))

    monkeypatch.setattr(R, "run_jobs", fake_run_jobs)
    plan = Plan(("rotate-grasp-cup", "place-cup-on-saucer"), ("oriented", "paper"), 1, 1, 1,
                compositions=("cup-rearrangement",))
    rows = R.table2(plan, str(tmp_path), {}, progress=False)
    assert sorted(ran) == [("oriented", "ind", default), ("paper", "ood", paper)]
    assert {(r["frame"], r["hold"], r["delay"], r["margin"], r["repose"], r["lift"]) for r in rows} == {
        ("oriented", *default), ("paper", *paper)}
    with open(comp / "oriented/ind.json") as f:
        assert json.load(f)["handover"]["margin"] == DEFAULT_MARGIN


def test_report_has_the_perception_ablation(tmp_path):
    rows = [{"task": "place-cup-on-saucer", "frame": f"oriented+{src}", "split": "ood", "episodes": 10,
             "success_rate": k / 10, **dict(zip(("ci_low", "ci_high"), wilson_interval(k, 10))),
             "failures": {"joint_limit": 0, "out_of_distribution": 10 - k - t, "tracking_error": t}}
            for src, k, t in (("truth", 9, 0), ("aruco", 6, 3))]
    summary = summarise([{"seed": 0, "success": True, "failure": None, "steps": 1}])
    table = [{"task": "place-cup-on-saucer", "frame": "oriented", "split": "ind", **summary}]
    plan = Plan(("place-cup-on-saucer",), ("oriented",), 1, 1, 1)
    write_report(str(tmp_path), table, plan, PAPER_TABLE1, 1.0, {}, perception_rows=rows)
    md = (tmp_path / "report.md").read_text()
    assert "| place-cup-on-saucer | aruco | ood | 60% [31%, 83%] (n=10) | 0 | 1 | 3 |" in md
    assert os.path.getsize(tmp_path / "fig8_perception.png") > 1000


def test_reproduce_keeps_the_papers_setting_beside_the_default(tmp_path):
    """The ``paper`` cell is Algorithm 1's frame trained on demonstrations that start at home
    and evaluated from home; a frame's cell starts with the approach (its own store)."""
    import json

    from acpl.policy import load
    from acpl.reproduce import reproduce

    plan = Plan(("place-cup-on-saucer",), ("oriented", "paper"), 1, 1, 2, jobs=1)
    reproduce(plan, str(tmp_path), progress=False)
    with open(tmp_path / "table1.json") as f:
        rows = json.load(f)
    assert [(r["frame"], r["split"]) for r in rows] == [("oriented", "ind"), ("oriented", "ood"), ("paper", "ind"), ("paper", "ood")]
    paper, default = load(str(tmp_path / "checkpoints/place-cup-on-saucer/paper")), load(str(tmp_path / "checkpoints/place-cup-on-saucer/oriented"))
    assert (paper.cfg.frame, paper.start_mode) == ("oriented-alg1", "home")
    assert (default.cfg.frame, default.start_mode) == ("oriented", "approach")
    with open(tmp_path / "results/place-cup-on-saucer/paper/ood.json") as f:
        assert json.load(f)["start_mode"] == "home"
    assert (tmp_path / "data-home/place-cup-on-saucer/summary.json").is_file()
    assert "| place-cup-on-saucer | paper |" in (tmp_path / "report.md").read_text()


def test_reproduce_trains_acpls_frames_with_the_sub_tasks_recipe_and_the_papers_setting_without(tmp_path, monkeypatch):
    """The teapot's push has a recipe (acpl.recipes): Table 1's frames train with it, the paper's setting
    keeps the paper's sampler and execution."""
    import acpl.reproduce as R
    from acpl.jsonio import write_json
    from acpl.policy import PolicyConfig

    plan = Plan(("rotate-grasp-teapot",), ("oriented", "global", "paper"), 1, 1, 1)
    for start in {R.cell_setting(f)[1] for f in plan.frames}:  # demonstrations "recorded": nothing collects
        write_json(os.path.join(R.data_dir(str(tmp_path), "rotate-grasp-teapot", start), "summary.json"), {})

    class Trained(Exception):
        pass

    jobs = []

    def fake_run_jobs(js, *a, **kw):
        jobs.extend(js)
        raise Trained

    monkeypatch.setattr(R, "run_jobs", fake_run_jobs)
    with pytest.raises(Trained):
        R.reproduce(plan, str(tmp_path), progress=False)
    cfgs = {os.path.basename(j[3]): PolicyConfig.from_json(j[2]) for j in jobs}
    assert sorted(cfgs) == ["global", "oriented", "paper"]
    for frame in ("oriented", "global"):
        c = cfgs[frame]
        assert (c.sampler, c.inference_steps, c.n_action_steps, c.temporal_ensemble) == ("flow", 2, 1, 0.01), frame
    d, p = PolicyConfig(), cfgs["paper"]
    assert (p.frame, p.sampler, p.n_action_steps, p.temporal_ensemble) == ("oriented-alg1", d.sampler, d.n_action_steps, None)


def test_progress_into_a_log_writes_a_few_whole_lines():
    """Not a terminal: no redraws, no line per set_postfix, the final count at the end."""
    import io

    from acpl.progress import progress_bar

    buf = io.StringIO()
    bar = progress_bar(range(500), desc="train", file=buf)
    for i in bar:
        bar.set_postfix(loss=f"{i:.3f}")
    text = buf.getvalue()
    assert "\r" not in text and len(text.strip().splitlines()) <= 3
    assert "500/500" in text.strip().splitlines()[-1]
    quiet = io.StringIO()
    for _ in progress_bar(range(5), file=quiet, enabled=False):
        pass
    assert quiet.getvalue() == ""


class _LiftingHand:
    """A robot and its perception in one: whatever it is told, the tool and the affordance it
    holds (a spoon's handle, 1.5 cm below the tool) rise 1 cm each step."""

    def __init__(self):
        self.T_aff = make_pose(rot_z(0.3), np.array([0.4, -0.2, 0.05]))
        self.T_cmd = self.tool_pose()

    def tool_pose(self):
        return make_pose(np.eye(3), self.T_aff[:3, 3] + np.array([0.0, 0.0, 0.015]))

    def gripper(self):
        return 1.0

    def last_command(self):
        return self.T_cmd

    def command(self, T_world_target, gripper):
        self.T_cmd = T_world_target
        self.T_aff = make_pose(self.T_aff[:3, :3], self.T_aff[:3, 3] + np.array([0.0, 0.0, 0.01]))
        return True

    def stop(self):
        pass

    def affordance(self):
        return self.T_aff.copy()

    def age(self):
        return 0.0


@pytest.mark.parametrize("hold", [True, False])
def test_a_held_frame_stays_where_the_affordance_stood_at_the_start(hold):
    """drive() builds a hold_frame policy's frame on the affordance's first observation, as
    acpl.data.episode_windows does in training; otherwise the frame follows the affordance."""
    from acpl.policy import PolicyConfig
    from acpl.runtime import drive

    class StandStill:
        cfg = PolicyConfig(frame="oriented", n_obs=2, horizon=4, n_action_steps=2, clock=False, hold_frame=hold,
                           held_site=None, tool_site=None)

        def predict(self, states, seed=None):
            return np.tile(np.r_[states[-1, :9], 1.0, 0.0], (4, 1))  # stay at the tool, closed, no progress

    hand, frames = _LiftingHand(), []
    start = hand.affordance()[:3, 3]
    drive(hand, hand, StandStill(), np.array([0.35, 0.0, 0.25]), np.zeros(3), max_steps=6,
          on_chunk=lambda T_ee, T_frame: frames.append(T_frame))
    origins = np.array([T[:3, 3] for T in frames])
    assert len(frames) == 3
    if hold:
        np.testing.assert_allclose(origins, np.broadcast_to(start, origins.shape), atol=1e-12)
    else:  # the oldest observation of each history: 0, 1 and 3 cm up
        np.testing.assert_allclose(origins[:, 2] - start[2], [0.0, 0.01, 0.03], atol=1e-9)


class _TurningGrip(_LiftingHand):
    """A hand holding a pot whose spout sits 20 cm ahead of the tool; the pot turns a further
    3 degrees in the fingers with every command (a grasp that slips)."""

    def __init__(self):
        super().__init__()
        self.turn = 0.0

    def T_tool_site(self):
        return make_pose(rot_z(self.turn), np.array([0.2, 0.0, 0.03]))

    def command(self, T_world_target, gripper):
        self.turn += np.deg2rad(3.0)
        return super().command(T_world_target, gripper)

    def site(self, name):
        assert name == "pot/spout"
        return self.tool_pose() @ self.T_tool_site()


def test_a_held_sites_targets_reach_the_hand_through_the_grasp_as_last_seen():
    """drive() with PolicyConfig.tool_site: the state's tool is the site as perception.site sees
    it, and each chunk's site targets become hand targets through the grasp at the chunk's
    last observation, so the commanded hand puts the site on its target as the grasp turns."""
    from acpl import frames as F
    from acpl.errors import InputError
    from acpl.geometry import invert_pose
    from acpl.policy import PolicyConfig
    from acpl.runtime import SafetyFilter, drive

    T_frame_target = make_pose(np.diag([1.0, -1.0, -1.0]), np.array([0.05, 0.0, 0.1]))

    class SpoutTo:
        cfg = PolicyConfig(frame="oriented", n_obs=2, horizon=4, n_action_steps=2, clock=False, tool_site="pot/spout",
                           held_site=None)

        def __init__(self):
            self.states = []

        def predict(self, states, seed=None):
            self.states.append(states)
            return F.encode_action(np.eye(4), np.repeat(T_frame_target[None], 4, 0), np.ones(4), np.zeros(4))

    hand, policy, chunks = _TurningGrip(), SpoutTo(), []
    T_world_site_start = hand.site("pot/spout")
    drive(hand, hand, policy, np.array([0.35, 0.0, 0.25]), np.zeros(3), max_steps=4,
          safety=SafetyFilter(max_step=10.0, max_turn=np.pi),
          on_chunk=lambda T_ee, T_frame: chunks.append((T_ee, T_frame, hand.T_tool_site())))
    assert len(chunks) == 2 and hand.turn > np.deg2rad(10)
    for T_ee, T_frame, T_tool_site in chunks:  # through the grasp as it was when the chunk was predicted
        np.testing.assert_allclose(T_ee[0] @ T_tool_site, T_frame @ T_frame_target, atol=1e-9)
    np.testing.assert_allclose(hand.last_command(), chunks[1][0][1], atol=1e-9)  # what was sent
    T_frame_site = invert_pose(chunks[0][1]) @ T_world_site_start
    np.testing.assert_allclose(policy.states[0][-1][F.StateLayout.TOOL_POSITION], T_frame_site[:3, 3], atol=1e-9)
    with pytest.raises(InputError, match="cannot see it: give the perception source a site"):
        drive(hand, _LiftingHand(), policy, np.array([0.35, 0.0, 0.25]), np.zeros(3), max_steps=1)


def test_a_held_site_is_shown_beside_the_hand_and_the_targets_stay_the_hands():
    """drive() with PolicyConfig.held_site: the state's tool entries are the hand's, its held
    entries the site as perception.site sees it now (the grasp turning), and the chunk's targets
    go to the hand unchanged; a perception source without site() is refused naming the setting."""
    from acpl import frames as F
    from acpl.errors import InputError
    from acpl.geometry import invert_pose
    from acpl.policy import PolicyConfig
    from acpl.runtime import SafetyFilter, drive

    T_frame_target = make_pose(np.diag([1.0, -1.0, -1.0]), np.array([0.05, 0.0, 0.1]))

    class HandTo:
        cfg = PolicyConfig(frame="oriented", n_obs=2, horizon=4, n_action_steps=2, clock=False, held_site="pot/spout",
                           tool_site=None)

        def __init__(self):
            self.states = []

        def predict(self, states, seed=None):
            self.states.append(states)
            return F.encode_action(np.eye(4), np.repeat(T_frame_target[None], 4, 0), np.ones(4), np.zeros(4))

    hand, policy, chunks = _TurningGrip(), HandTo(), []
    drive(hand, hand, policy, np.array([0.35, 0.0, 0.25]), np.zeros(3), max_steps=4,
          safety=SafetyFilter(max_step=10.0, max_turn=np.pi),
          on_chunk=lambda T_ee, T_frame: chunks.append((T_ee, T_frame, hand.site("pot/spout"), hand.tool_pose())))
    assert len(chunks) == 2
    k = F.held_offset("oriented")
    for states, (T_ee, T_frame, T_world_site, T_world_tool) in zip(policy.states, chunks):
        np.testing.assert_allclose(T_ee[0], T_frame @ T_frame_target, atol=1e-9)  # the hand's own target
        T_frame_site = invert_pose(T_frame) @ T_world_site
        np.testing.assert_allclose(states[-1][k:k + 3], T_frame_site[:3, 3], atol=1e-9)
        np.testing.assert_allclose(states[-1][F.StateLayout.TOOL_POSITION], (invert_pose(T_frame) @ T_world_tool)[:3, 3],
                                   atol=1e-9)
    assert not np.allclose(policy.states[0][-1][k + 3:k + 9], policy.states[1][-1][k + 3:k + 9])  # the grasp turned
    with pytest.raises(InputError, match=r"state shows the held object's site 'pot/spout' \(PolicyConfig.held_site\)"):
        drive(hand, _LiftingHand(), policy, np.array([0.35, 0.0, 0.25]), np.zeros(3), max_steps=1)


class _StillHand(_LiftingHand):
    """A robot and its perception in one that goes wherever it is told, the affordance standing still."""

    def command(self, T_world_target, gripper):
        self.T_cmd = T_world_target
        return True


@pytest.mark.parametrize("m", [0.01, -0.5])
def test_temporal_ensembling_executes_the_weighted_mean_of_every_chunk_for_the_step(m):
    """PolicyConfig.temporal_ensemble (ACT's): a chunk every step, and each command is the mean of
    every stored chunk's target for that step, weights exp(-m i) from the oldest; positions
    linearly, rotations about one axis at the angle of their weighted (cos, sin)."""
    from acpl import frames as F
    from acpl.policy import PolicyConfig
    from acpl.runtime import SafetyFilter, drive

    horizon = 4

    class KthChunk:  # chunk k: every action at x = 0.4 + 0.01 k, turned 0.1 k rad about z
        cfg = PolicyConfig(frame="global", n_obs=2, horizon=horizon, n_action_steps=1, clock=False, held_site=None,
                           tool_site=None, temporal_ensemble=m)

        def __init__(self):
            self.k = 0

        def predict(self, states, seed=None):
            T = make_pose(rot_z(0.1 * self.k), np.array([0.4 + 0.01 * self.k, 0.0, 0.2]))
            self.k += 1
            return F.encode_action(np.eye(4), np.repeat(T[None], horizon, 0), np.ones(horizon), np.zeros(horizon))

    hand, policy, sent = _StillHand(), KthChunk(), []
    r = drive(hand, hand, policy, np.array([0.35, 0.0, 0.25]), np.zeros(3), max_steps=7,
              safety=SafetyFilter(max_step=10.0, max_turn=np.pi), on_step=lambda: sent.append(hand.last_command()))
    assert r.chunks == 7
    for t, T in enumerate(sent):
        k = np.arange(max(0, t - horizon + 1), t + 1)  # the chunks whose horizon covers step t, oldest first
        w = np.exp(-m * np.arange(len(k)))
        assert T[0, 3] == pytest.approx(0.4 + 0.01 * (w @ k) / w.sum(), abs=1e-12)
        yaw = np.arctan2(w @ np.sin(0.1 * k), w @ np.cos(0.1 * k))
        assert np.arctan2(T[1, 0], T[0, 0]) == pytest.approx(yaw, abs=1e-9)
    assert sent[-1][0, 3] < 0.4 + 0.01 * 6 - 0.005  # not the newest chunk's target alone

    with pytest.raises(Exception, match="temporal_ensemble must be null"):
        PolicyConfig(temporal_ensemble="yes")


def test_stage_timings_survive_a_resumed_run(tmp_path):
    """A reproduction that resumes reuses earlier stages at no time; their timings stay in
    OUT/timings.json, so the report still says what each took when it ran."""
    from acpl.reproduce import StageTimings

    path = str(tmp_path / "out" / "timings.json")
    first = StageTimings(path)
    first["train rotate-grasp-cup/oriented"] = 375.4
    again = StageTimings(path)
    assert again == {"train rotate-grasp-cup/oriented": 375.4}
    again["eval rotate-grasp-cup/oriented/ind"] = 33
    assert StageTimings(path) == {"train rotate-grasp-cup/oriented": 375.4, "eval rotate-grasp-cup/oriented/ind": 33.0}
    bad = tmp_path / "bad.json"
    bad.write_text('["not", "timings"]')
    with pytest.raises(ValueError, match="bad.json is not a stage-timings file"):
        StageTimings(str(bad))


def test_reproduce_runs_one_job_per_usable_core_unless_told(tmp_path, monkeypatch):
    """Trainings and cells are single-threaded jobs: by default as many side by side as there are usable cores."""
    import argparse

    import acpl.reproduce as R

    jobs = []
    monkeypatch.setattr(R, "reproduce", lambda plan, out, **kw: jobs.append(plan.jobs) or 0)
    monkeypatch.setattr(R, "usable_cores", lambda: 6)
    R.run(argparse.Namespace(out=str(tmp_path)))
    R.run(argparse.Namespace(out=str(tmp_path), jobs=3))
    assert jobs == [6, 3]
