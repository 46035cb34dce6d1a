"""acpl study: config validation, pooling over training seeds, a tiny end-to-end run."""

import json
import os
from dataclasses import replace

import pytest

from acpl.study import (StudyConfig, StudyConfigError, Variant, cell_path, paired, report_paired, report_study, run_study,
                        study_markdown, summarise)

TINY_POLICY = {"steps": 3, "down_dims": [8, 16], "step_embed_dim": 8, "groups": 4, "batch_size": 16,
               "warmup_steps": 1, "noise_copies": 0, "plateau_restarts": 0}


@pytest.mark.parametrize("d, match", [
    ({"variants": [{"name": "a", "frame": "camera"}]}, "variant 'a': unknown frame 'camera'"),
    ({"variants": [{"name": "a", "start": "teleport"}]}, "variant 'a': unknown start mode 'teleport'"),
    ({"variants": [{"name": "a", "arm": "soft"}]}, "variant 'a': unknown arm 'soft'; choose from kitchen, stiff"),
    ({"variants": [{"name": "a", "spread": "grid"}]}, "variant 'a': unknown spread 'grid'; choose one of random, even"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "a", "spread": "even"}]}, "spread 'random', demos split 'train'"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "a", "demos_split": "spread-any"}]},
     "demos split 'train' and 10 demonstrations, not"),
    ({"variants": [{"name": "a", "demos_split": "ood"}]}, "variant 'a': unknown demos_split 'ood'; choose one of train,"),
    ({"variants": [{"name": "a", "demos": 0}]}, "variant 'a': demos must be a whole number >= 1, got 0"),
    ({"variants": [{"name": "a", "held_turn": [5]}]}, r"variant 'a': held_turn must be \[low, high\] in degrees, got \[5\]"),
    ({"variants": [{"name": "a", "held_turn": [0, 90]}]}, r"variant 'a': a held object's turn \(degrees\) range must be two finite"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "a", "demos": 3}]}, "and 10 demonstrations, not"),
    ({"variants": [{"name": "a", "instances": -2}]}, "variant 'a': instances must be an integer >= 0"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "a", "arm": "stiff"}]},
     "needs its frame 'oriented', start 'approach', arm 'kitchen'"),
    ({"variants": [{"name": "a", "policy": {"stepz": 3}}]}, r"variant 'a': unknown policy settings \['stepz'\]"),
    ({"variants": [{"name": "a"}, {"name": "a"}]}, r"repeated: \['a'\]"),
    ({"variants": [{"name": "a", "colour": "red"}]}, r"unknown keys \['colour'\]"),
    ({"variants": [{"name": "a"}], "episodez": 3}, r"unknown study settings \['episodez'\]"),
    ({"variants": [{"name": "a"}], "tasks": ["make-coffee"]}, r"unknown or no tasks \['make-coffee'\]"),
    ({"variants": [{"name": "a"}], "episodes": 0}, "episodes must be at least 1"),
    ({"variants": []}, "at least one variant"),
    ({"variants": [{"name": "a", "policy": {"sampler": "euler"}}]}, "variant 'a': sampler 'euler' is not one of"),
    ({"variants": [{"name": "a", "policy": {"round_afford": "yes"}}]}, "round_afford must be true, false or null"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "c"}]}, "checkpoints 'c' must name a variant of the config"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "a", "policy": {"steps": 9}}]},
     r"it may only change sampler, inference_steps, n_action_steps, temporal_ensemble, not \['steps'\]"),
    ({"variants": [{"name": "a"}, {"name": "b", "checkpoints": "a", "frame": "global"}]},
     "needs its frame 'oriented', start 'approach', arm 'kitchen'"),
    ({"variants": [{"name": "a"}, {"name": "b", "teacher": "a", "distil": {}}]},
     "its teacher 'a' must be a flow policy"),
    ({"variants": [{"name": "a", "policy": {"sampler": "flow"}}, {"name": "b", "teacher": "a"}]},
     "teacher and distil go together"),
    ({"variants": [{"name": "a", "policy": {"sampler": "flow"}}, {"name": "b", "teacher": "a", "distil": {"steps": 0}}]},
     "distillation steps must be >= 1"),
    ({"variants": [{"name": "a"}], "table1": {"camera": "a"}}, "table1 column 'camera' is not one of the paper's"),
    ({"variants": [{"name": "a"}], "table1": {"global": "b"}}, "table1 column 'global' names no variant of the config: 'b'"),
    ({"variants": [{"name": "a"}], "chains": {"compositions": ["tea-party"]}}, r"chains: unknown compositions \['tea-party'\]"),
    ({"variants": [{"name": "a"}], "chains": {"runs": [{"variant": "b"}]}}, "chains run 'b' names no variant of the config"),
    ({"variants": [{"name": "a"}], "chains": {"runs": [{"variant": "a", "hold": 0}]}}, "chains run 'a\\+hold0': .*at least 1"),
    ({"variants": [{"name": "a"}], "chains": {"runs": [{"variant": "a", "handover": "clock"}]}},
     "hand-over rule 'clock' is not one of progress, done, oracle"),
    ({"variants": [{"name": "a"}], "chains": {"runs": [{"variant": "a"}, {"variant": "a", "hold": 1}]}},
     r"run names must be unique; repeated: \['a'\]"),
    ({"variants": [{"name": "a"}], "chains": {"runs": [{"variant": "a", "colour": 1}]}}, r"unknown keys \['colour'\]"),
    ({"variants": [{"name": "a"}], "chains": {"rounds": []}}, r"chains: unknown keys \['rounds'\]"),
])
def test_bad_configs_name_what_is_wrong(d, match):
    with pytest.raises(StudyConfigError, match=match):
        StudyConfig.from_json(d)


def test_round_afford_from_the_task_follows_each_sub_tasks_declaration():
    v = Variant("r", policy={"round_afford": "task"}).validate()
    assert v.policy_config(0, "pour-tea").round_afford is True  # the cup's rim
    assert v.policy_config(0, "rotate-grasp-cup").round_afford is False  # the handle
    assert v.policy_config(0).round_afford is False


def _cell(path, seed, outcomes, failure="out_of_distribution", reasons=None):
    rows = [{"seed": 1000 + i, "success": ok, "failure": None if ok else failure, "steps": 10} for i, ok in enumerate(outcomes)]
    k = sum(outcomes)
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, "w") as f:
        json.dump({"episodes": len(rows), "success_rate": k / len(rows), "train_seed": seed, "per_episode": rows,
                   "failures": {"joint_limit": 0, "out_of_distribution": len(rows) - k, "tracking_error": 0},
                   **({} if reasons is None else {"reasons": reasons})}, f)


def test_summary_pools_seeds_with_a_wilson_interval(tmp_path):
    cfg = StudyConfig([Variant("v", "oriented")], tasks=("place-cup-on-saucer",), seeds=(0, 1, 2), splits=("ood",)).validate()
    for seed, outcomes in ((0, [True] * 10), (1, [True] * 5 + [False] * 5)):  # seed 2 not measured yet
        _cell(cell_path(str(tmp_path), "v", "place-cup-on-saucer", seed, "ood"), seed, outcomes,
              reasons={"tipped": 2, "timed_out": 3} if seed == 1 else {})
    (row,) = summarise(cfg, str(tmp_path))["rows"]
    assert (row["successes"], row["episodes"]) == (15, 20)
    assert row["per_seed"] == {"0": 1.0, "1": 0.5}
    assert row["ci_low"] == pytest.approx(0.531, abs=1e-3) and row["ci_high"] == pytest.approx(0.888, abs=1e-3)
    assert row["failures"]["out_of_distribution"] == 5
    md = study_markdown(summarise(cfg, str(tmp_path)))
    assert "75% [53%, 89%] (15/20)" in md and "100% / 50%" in md
    assert "| 0/5/0: timed out 3, tipped 2 |" in md  # the class, then what ended the failures, most first
    assert "| — / — |" in md  # no checkpoint, no training loss


def test_paired_counts_episodes_with_the_same_seed_and_start_and_skips_unshared_seeds(tmp_path):
    cfg = StudyConfig([Variant("a", "oriented"), Variant("b", "oriented")], tasks=("place-cup-on-saucer",),
                      seeds=(0, 1, 2), splits=("ood",)).validate()
    out = str(tmp_path)
    _cell(cell_path(out, "a", "place-cup-on-saucer", 0, "ood"), 0, [True, True, True, False, True])
    _cell(cell_path(out, "b", "place-cup-on-saucer", 0, "ood"), 0, [True, False, False, False])  # one start fewer
    _cell(cell_path(out, "a", "place-cup-on-saucer", 1, "ood"), 1, [False, True])
    _cell(cell_path(out, "b", "place-cup-on-saucer", 1, "ood"), 1, [True, True])
    _cell(cell_path(out, "a", "place-cup-on-saucer", 2, "ood"), 2, [True] * 3)  # b has no seed 2: not paired
    (row,) = paired(cfg, out, "a", "b")
    assert row["seeds"] == [0, 1] and row["pairs"] == 6
    assert (row["both"], row["only_a"], row["only_b"], row["neither"]) == (2, 2, 1, 1)
    assert row["a_rate"] == pytest.approx(4 / 6) and row["b_rate"] == pytest.approx(3 / 6)
    assert row["p"] == pytest.approx(1.0)
    report_paired(cfg, out, "a", "b")
    md = (tmp_path / "paired-a-vs-b.md").read_text()
    assert "| place-cup-on-saucer | OOD | 0, 1 | 6 | 67% | 50% | 2 | 2 | 1 | 1 | 1 |" in md
    with pytest.raises(StudyConfigError, match="no variant 'c' in the study; choose from a, b"):
        paired(cfg, out, "a", "c")


def test_table1_puts_each_frames_variant_in_its_column_beside_the_paper(tmp_path):
    cfg = StudyConfig([Variant("ori", "oriented"), Variant("glo", "global")], tasks=("place-cup-on-saucer",),
                      seeds=(0, 1), table1={"oriented": "ori", "global": "glo"}).validate()
    for seed in (0, 1):
        for split, ok in (("ind", [True] * 10), ("ood", [True] * 9 + [False])):
            _cell(cell_path(str(tmp_path), "ori", "place-cup-on-saucer", seed, split), seed, ok)
    _cell(cell_path(str(tmp_path), "glo", "place-cup-on-saucer", 0, "ood"), 0, [False] * 10)
    report_study(cfg, str(tmp_path))
    with open(tmp_path / "table1.md") as f:
        row = f.read().splitlines()[2]
    assert row == ("| place-cup-on-saucer | 100% [84%, 100%] / 90% [70%, 97%] (n 20/20, 2 seeds) | 100% / 100% | "
                   "— / 0% [0%, 28%] (n 10, 1 seed) | 9% / 0% |")


def test_a_table1_column_of_several_variants_takes_each_rows_first_measured_one(tmp_path):
    """A default measured by two variants on different sub-tasks: each row names the one it shows."""
    tasks = ("place-cup-on-saucer", "rotate-grasp-cup")
    cfg = StudyConfig([Variant("round", "oriented", tasks=tasks[:1]), Variant("plain", "oriented")], tasks=tasks,
                      seeds=(0,), table1={"oriented": ["round", "plain"]}).validate()
    _cell(cell_path(str(tmp_path), "round", tasks[0], 0, "ind"), 0, [True] * 10)
    _cell(cell_path(str(tmp_path), "plain", tasks[0], 0, "ind"), 0, [False] * 10)
    _cell(cell_path(str(tmp_path), "plain", tasks[1], 0, "ind"), 0, [True] * 5 + [False] * 5)
    report_study(cfg, str(tmp_path))
    rows = (tmp_path / "table1.md").read_text().splitlines()
    assert "oriented (`round` / `plain`)" in rows[0]
    assert "| place-cup-on-saucer | 100% [72%, 100%] / — (`round`, n 10, 1 seed) |" in rows[2]
    assert "| rotate-grasp-cup | 50% [24%, 76%] / — (`plain`, n 10, 1 seed) |" in rows[3]
    with pytest.raises(StudyConfigError, match="names no variant of the config: 'gone'"):
        replace(cfg, table1={"oriented": ["round", "gone"]}).validate()


def test_each_seeds_final_training_loss_is_reported_beside_its_success(tmp_path):
    """A seed that stayed on the loss plateau must be visible in the table, not only as a low rate."""
    cfg = StudyConfig([Variant("v", "oriented")], tasks=("place-cup-on-saucer",), seeds=(0, 1), splits=("ood",)).validate()
    for seed, loss in ((0, 0.0981), (1, 0.0089)):
        ck = tmp_path / "checkpoints" / f"s{seed}"
        ck.mkdir(parents=True)
        (ck / "history.json").write_text(json.dumps({"train_loss": [1.0, 0.5], "final_loss": loss}))
        path = cell_path(str(tmp_path), "v", "place-cup-on-saucer", seed, "ood")
        _cell(path, seed, [seed == 1] * 4)
        with open(path) as f:
            cell = json.load(f)
        cell["checkpoint"] = str(ck)  # a cell written before cells kept the loss: read from its checkpoint
        with open(path, "w") as f:
            json.dump(cell, f)
    (row,) = summarise(cfg, str(tmp_path))["rows"]
    assert row["train_loss_per_seed"] == {"0": 0.0981, "1": 0.0089}
    assert "| 0.098 / 0.009 |" in study_markdown(summarise(cfg, str(tmp_path)))


def test_tiny_study_runs_resumes_and_refuses_a_changed_variant(tmp_path):
    out = str(tmp_path / "study")
    cfg = StudyConfig([Variant("tiny", "oriented", "approach", TINY_POLICY)], tasks=("place-cup-on-saucer",),
                      seeds=(0,), episodes=1, demos=2, splits=("ood",), jobs=1).validate()
    summary = run_study(cfg, out, progress=False)
    (row,) = summary["rows"]
    assert row["episodes"] == 1 and row["start"] == "approach"
    path = cell_path(out, "tiny", "place-cup-on-saucer", 0, "ood")
    with open(path) as f:
        cell = json.load(f)
    assert cell["start_mode"] == "approach" and cell["per_episode"][0]["approach_steps"] > 0
    assert cell["train_loss"] > 0  # the checkpoint's final smoothed loss, kept with its cell
    for name in ("study.json", "study.md", "study.png"):
        assert os.path.isfile(os.path.join(out, name))
    mtime = os.path.getmtime(path)
    run_study(cfg, out, progress=False)  # everything exists: nothing is recomputed
    assert os.path.getmtime(path) == mtime
    assert report_study(cfg, out)["rows"] == summary["rows"]
    changed = StudyConfig([Variant("tiny", "global", "approach", TINY_POLICY)], tasks=cfg.tasks, seeds=(0,), episodes=1,
                          demos=2, splits=("ood",), jobs=1)
    with pytest.raises(StudyConfigError, match="variant 'tiny' in .* was measured with other settings"):
        run_study(changed, out, progress=False)
    # A variant that samples tiny's very checkpoints another way: no new training, same seeds.
    ddim = Variant("tiny-ddim", "oriented", "approach", {"sampler": "ddim", "inference_steps": 2}, checkpoints="tiny")
    grown = StudyConfig([cfg.variants[0], ddim], tasks=cfg.tasks, seeds=(0,), episodes=1, demos=2, splits=("ood",),
                        jobs=1).validate()
    rows = run_study(grown, out, progress=False)["rows"]
    assert [r["variant"] for r in rows] == ["tiny", "tiny-ddim"]
    assert not os.path.exists(os.path.join(out, "checkpoints", "tiny-ddim"))
    with open(cell_path(out, "tiny-ddim", "place-cup-on-saucer", 0, "ood")) as f:
        cell = json.load(f)
    assert (cell["sampler"], cell["inference_steps"]) == ("ddim", 2)
    assert cell["checkpoint"].endswith(os.path.join("checkpoints", "tiny", "place-cup-on-saucer", "s0"))
    assert cell["per_episode"][0]["seed"] == 1000  # the same evaluation seeds as tiny's cell
    assert "tiny's policies, sampler=ddim" in study_markdown(report_study(grown, out))


def test_a_distilled_variant_trains_its_teacher_then_its_student(tmp_path):
    out = str(tmp_path / "study")
    teacher = Variant("flow", policy={**TINY_POLICY, "sampler": "flow", "inference_steps": 2})
    student = Variant("flow-1d", policy={"sampler": "flow", "inference_steps": 1}, teacher="flow",
                      distil={"steps": 2, "teacher_steps": 2, "batch_size": 8})
    cfg = StudyConfig([teacher, student], tasks=("place-cup-on-saucer",), seeds=(0,), episodes=1, demos=2,
                      splits=("ood",), jobs=1).validate()
    rows = run_study(cfg, out, progress=False)["rows"]
    assert [r["variant"] for r in rows] == ["flow", "flow-1d"]
    with open(cell_path(out, "flow-1d", "place-cup-on-saucer", 0, "ood")) as f:
        cell = json.load(f)
    assert cell["checkpoint"].endswith(os.path.join("checkpoints", "flow-1d", "place-cup-on-saucer", "s0"))
    assert (cell["sampler"], cell["inference_steps"]) == ("flow", 1) and cell["train_seconds"] > 0
    with open(os.path.join(cell["checkpoint"], "config.json")) as f:
        meta = json.load(f)
    assert meta["policy"]["extra"]["distilled"]["teacher_steps"] == 2
    assert "flow distilled (steps=2" in study_markdown(report_study(cfg, out))


def test_a_changed_default_is_noticed_through_the_recorded_settings(tmp_path):
    """A study folder records every setting a variant resolves to; should acpl's defaults
    change under a variant that overrides nothing, its old cells are refused, not pooled."""
    from acpl.study import _check_same_variants

    out = str(tmp_path)
    cfg = StudyConfig([Variant("plain")], tasks=("place-cup-on-saucer",)).validate()
    _check_same_variants(out, cfg)
    with open(os.path.join(out, "config.json")) as f:
        record = json.load(f)
    (v,) = record["variants"]
    assert v["resolved"]["steps"] == 3000 and "seed" not in v["resolved"]
    v["resolved"]["steps"] = 1500  # as if measured when the default was 1500
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(record, f)
    with pytest.raises(StudyConfigError, match="variant 'plain' in .* was measured with other settings"):
        _check_same_variants(out, cfg)


def test_a_record_from_before_the_mirror_is_read_as_made_without_it(tmp_path):
    """Folders measured before PolicyConfig.mirror hold recordings that declare no mirror, so the
    declared default (None) trains on them as their cells were trained; an explicit mirror is new."""
    from acpl.study import _check_same_variants

    out = str(tmp_path)
    cfg = StudyConfig([Variant("plain")], tasks=("rotate-grasp-teapot",)).validate()
    _check_same_variants(out, cfg)
    with open(os.path.join(out, "config.json")) as f:
        record = json.load(f)
    assert record["variants"][0]["resolved"]["mirror"] is None
    del record["variants"][0]["resolved"]["mirror"]
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(record, f)
    _check_same_variants(out, cfg)  # no error
    with open(os.path.join(out, "config.json")) as f:
        del_again = json.load(f)
    del del_again["variants"][0]["resolved"]["mirror"]
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(del_again, f)
    mirrored = StudyConfig([Variant("plain", policy={"mirror": True})], tasks=("rotate-grasp-teapot",)).validate()
    with pytest.raises(StudyConfigError, match="variant 'plain' in .* was measured with other settings"):
        _check_same_variants(out, mirrored)


def test_each_arm_has_its_own_demonstrations_and_older_records_mean_the_kitchen_arm(tmp_path):
    from acpl.study import _check_same_variants, data_path

    out = str(tmp_path)
    assert data_path(out, "approach", "kitchen", "pour-tea") == os.path.join(out, "data", "approach", "pour-tea")
    assert data_path(out, "approach", "stiff", "pour-tea") == os.path.join(out, "data", "approach-stiff", "pour-tea")
    assert data_path(out, "approach", "kitchen", "pour-tea", "even") == os.path.join(out, "data", "approach-even", "pour-tea")
    assert data_path(out, "approach", "kitchen", "pour-tea", "random", "spread-any") == os.path.join(
        out, "data", "approach-spread-any", "pour-tea")
    few = StudyConfig([Variant("plain"), Variant("three", demos=3), Variant("ten", demos=10)], tasks=("pour-tea",)).validate()
    assert few.variants[1].data_dir(out, "pour-tea", few) == os.path.join(out, "data", "approach-n3", "pour-tea")
    assert few.variants[2].data_dir(out, "pour-tea", few) == few.variants[0].data_dir(out, "pour-tea", few)
    turned = StudyConfig([Variant("turned", spread="even", held_turn=[0, 12])], tasks=("pour-tea",)).validate()
    assert turned.variants[0].data_dir(out, "pour-tea", turned) == os.path.join(out, "data", "approach-even-turn0..12",
                                                                               "pour-tea")
    cfg = StudyConfig([Variant("plain")], tasks=("place-cup-on-saucer",)).validate()
    _check_same_variants(out, cfg)
    with open(os.path.join(out, "config.json")) as f:
        record = json.load(f)
    del record["variants"][0]["arm"], record["variants"][0]["spread"]
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(record, f)
    _check_same_variants(out, cfg)  # no error: measured on the kitchen arm
    stiff = StudyConfig([Variant("plain", arm="stiff")], tasks=("place-cup-on-saucer",)).validate()
    with pytest.raises(StudyConfigError, match="measured with other settings"):
        _check_same_variants(out, stiff)
    even = StudyConfig([Variant("plain", spread="even")], tasks=("place-cup-on-saucer",)).validate()
    with pytest.raises(StudyConfigError, match="measured with other settings"):
        _check_same_variants(out, even)
    row = {"variant": "plain", "task": "pour-tea", "split": "ind", "successes": 1, "episodes": 1, "success_rate": 1.0,
           "ci_low": 0.2, "ci_high": 1.0, "per_seed": {"0": 1.0}, "train_loss_per_seed": {"0": 0.01},
           "failures": {"joint_limit": 0, "out_of_distribution": 0, "tracking_error": 0}, "seconds_per_episode": 1.0}
    md = study_markdown({"config": stiff.to_json(), "rows": [row]})
    assert "| plain | oriented | approach, stiff arm |" in md
    held_out = StudyConfig([Variant("plain", instances=10)], tasks=("place-cup-on-saucer",)).validate()
    with pytest.raises(StudyConfigError, match="measured with other settings"):
        _check_same_variants(out, held_out)  # cells on the nominal set are not cells on instances
    md = study_markdown({"config": held_out.to_json(), "rows": [row]})
    assert "| plain | oriented | approach, 10 held-out instances |" in md


def test_a_record_from_before_a_setting_existed_still_matches(tmp_path):
    """A setting added later (the clock) is absent from older records; they were made with
    its legacy value, so the same variant still resumes there."""
    from acpl.study import _check_same_variants

    out = str(tmp_path)
    cfg = StudyConfig([Variant("plain", policy={"clock": False})], tasks=("place-cup-on-saucer",)).validate()
    _check_same_variants(out, cfg)
    with open(os.path.join(out, "config.json")) as f:
        record = json.load(f)
    del record["variants"][0]["resolved"]["clock"]
    with open(os.path.join(out, "config.json"), "w") as f:
        json.dump(record, f)
    _check_same_variants(out, cfg)  # no error
    clocked = StudyConfig([Variant("plain", policy={"clock": True})], tasks=("place-cup-on-saucer",)).validate()
    with pytest.raises(StudyConfigError, match="measured with other settings"):
        _check_same_variants(out, clocked)


def test_cli_keeps_the_source_of_a_variant_that_reuses_checkpoints(tmp_path):
    """`acpl study --variants b` where b evaluates a's checkpoints keeps a in the config
    (it used to refuse: b's source had been filtered out)."""
    from acpl.cli import main

    cfg = {"tasks": ["place-cup-on-saucer"], "variants": [
        {"name": "a"}, {"name": "b", "checkpoints": "a", "policy": {"n_action_steps": 4}}]}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(cfg))
    assert main(["study", str(path), "--out", str(tmp_path / "out"), "--report-only", "--variants", "b"]) == 0


def test_cli_keeps_table1_columns_of_the_variants_it_keeps(tmp_path):
    """`acpl study --variants c` with a table1 naming a and b runs c alone (it used to refuse:
    table1 named variants that had been filtered out)."""
    from acpl.cli import main

    cfg = {"tasks": ["place-cup-on-saucer"], "variants": [{"name": "a"}, {"name": "b", "frame": "global"}, {"name": "c"}],
           "table1": {"oriented": "a", "global": "b"}}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(cfg))
    assert main(["study", str(path), "--out", str(tmp_path / "out"), "--report-only", "--variants", "c"]) == 0
    assert not (tmp_path / "out" / "table1.md").exists()
    assert main(["study", str(path), "--out", str(tmp_path / "out"), "--report-only", "--variants", "b"]) == 0
    assert "global (`b`)" in (tmp_path / "out" / "table1.md").read_text()


def test_ray_runs_the_same_cells_as_the_process_pool(tmp_path):
    """``--ray``: the same plan and seeds give the same cells as local processes."""
    pytest.importorskip("ray")  # in the dev extra, so CI runs this
    import shutil

    cfg = StudyConfig([Variant("tiny", "oriented", "approach", TINY_POLICY)], tasks=("place-cup-on-saucer",),
                      seeds=(0, 1), episodes=1, demos=2, splits=("ood",), jobs=2).validate()
    local, on_ray = str(tmp_path / "local"), str(tmp_path / "ray")
    a = run_study(cfg, local, progress=False)
    os.makedirs(on_ray)
    shutil.copytree(os.path.join(local, "data"), os.path.join(on_ray, "data"))  # the same demonstrations
    b = run_study(cfg, on_ray, progress=False, ray="local")
    untimed = [[{k: v for k, v in r.items() if k != "seconds_per_episode"} for r in x["rows"]] for x in (a, b)]
    assert untimed[0] == untimed[1] and len(untimed[0]) == 1
    for seed in (0, 1):
        cells = []
        for out in (local, on_ray):
            with open(cell_path(out, "tiny", "place-cup-on-saucer", seed, "ood")) as f:
                cells.append(json.load(f))
        assert cells[0]["per_episode"] == cells[1]["per_episode"]


def test_the_default_path_does_not_import_ray():
    import subprocess
    import sys

    code = "import sys, acpl.cli, acpl.study, acpl.reproduce, acpl.compute; sys.exit('ray' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


CHAINED = {"variants": [{"name": "tiny", "policy": TINY_POLICY},
                        {"name": "tiny-rim", "policy": {**TINY_POLICY, "tool_site": "cup/rim"},
                         "tasks": ["place-cup-on-saucer"]}],
           "tasks": ["rotate-grasp-cup", "place-cup-on-saucer"],
           "seeds": [0], "episodes": 1, "demos": 2, "splits": ["ood"], "jobs": 1,
           "chains": {"compositions": ["cup-rearrangement", "add-sugar"], "episodes": 1,
                      "runs": [{"variant": "tiny"}, {"variant": "tiny", "handover": "oracle"},
                               {"variant": "tiny", "handover": "done", "hold": 8},
                               {"variant": "tiny", "swap": {"place-cup-on-saucer": "tiny-rim"}}]}}


@pytest.fixture(scope="module")
def chained_study(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("chained") / "study")
    cfg = StudyConfig.from_json(CHAINED)
    return out, cfg, run_study(cfg, out, progress=False)


def test_chains_stage_chains_the_study_checkpoints_per_hand_over_rule(chained_study):
    """The chains stage runs once the sub-tasks' checkpoints exist, one cell per run,
    composition, seed and split, and resumes; a study without every sub-task of a
    composition does not chain it."""
    from acpl.study import chain_cell_path

    out, cfg, summary = chained_study
    assert cfg.chained() == ["cup-rearrangement"]  # add-sugar's sub-tasks are not in the study
    runs = {r["run"]: r for r in summary["chains"]}
    assert sorted(runs) == ["tiny", "tiny+done+hold8", "tiny+oracle", "tiny+place-cup-on-saucer=tiny-rim"]
    assert runs["tiny+oracle"]["handover"] == "oracle" and runs["tiny"]["handover"] == "progress"
    assert runs["tiny+done+hold8"]["handover"] == "done x8"
    for name, r in runs.items():
        assert r["episodes"] == 1 and r["reached"]["rotate-grasp-cup"] == 1
        with open(chain_cell_path(out, name, "cup-rearrangement", 0, "ood")) as f:
            cell = json.load(f)
        assert cell["per_episode"][0]["seed"] == 1000 and r["handover"].startswith(cell["handover"]["rule"])
        assert cell["checkpoints"][0].endswith(os.path.join("checkpoints", "tiny", "rotate-grasp-cup", "s0"))
        placer = "tiny-rim" if "=" in name else "tiny"  # a swap chains one sub-task's policy from another variant
        assert cell["checkpoints"][1].endswith(os.path.join("checkpoints", placer, "place-cup-on-saucer", "s0"))
    with open(os.path.join(out, "chains.md")) as f:
        md = f.read()
    assert "| tiny+oracle | oracle | cup-rearrangement | OOD |" in md
    path = chain_cell_path(out, "tiny", "cup-rearrangement", 0, "ood")
    mtime = os.path.getmtime(path)
    run_study(cfg, out, progress=False)
    assert os.path.getmtime(path) == mtime  # resumed: nothing chained again
    # a checkpoint without a done detector (trained before they existed) gets one before a done chain runs
    from acpl.done import SETTINGS

    ck = os.path.join(out, "checkpoints", "tiny", "place-cup-on-saucer", "s0")
    os.remove(os.path.join(ck, SETTINGS))
    os.remove(chain_cell_path(out, "tiny+done+hold8", "cup-rearrangement", 0, "ood"))
    run_study(cfg, out, progress=False)
    assert os.path.isfile(os.path.join(ck, SETTINGS))
    assert os.path.isfile(chain_cell_path(out, "tiny+done+hold8", "cup-rearrangement", 0, "ood"))
    one = StudyConfig.from_json({**CHAINED, "tasks": ["rotate-grasp-cup"]})
    assert one.chained() == [] and report_study(one, out)["chains"] == []


def test_choosing_a_swapped_in_variant_chooses_its_chains_run(chained_study, tmp_path, capsys):
    """acpl study --variants V also runs the chains runs that swap V's policy in, and the
    variant they chain around it comes along for its checkpoints, not to be evaluated."""
    from acpl.cli import main

    out, _, _ = chained_study
    path = tmp_path / "chained.json"
    path.write_text(json.dumps(CHAINED))
    assert main(["study", str(path), "--variants", "tiny-rim", "--report-only", "--out", out]) == 0
    with open(os.path.join(out, "study.json")) as f:
        summary = json.load(f)
    assert [r["run"] for r in summary["chains"]] == ["tiny+place-cup-on-saucer=tiny-rim"]
    assert {r["variant"] for r in summary["rows"]} == {"tiny-rim"}
    # without chains, nothing comes along for them
    assert main(["study", str(path), "--variants", "tiny-rim", "--compositions", "none", "--report-only",
                 "--out", out]) == 0
    with open(os.path.join(out, "study.json")) as f:
        summary = json.load(f)
    assert summary["chains"] == [] and {r["variant"] for r in summary["rows"]} == {"tiny-rim"}
    # --runs names the chains runs: the one it is paired with comes along beside the swap's
    assert main(["study", str(path), "--variants", "tiny-rim", "--runs", "tiny", "tiny+place-cup-on-saucer=tiny-rim",
                 "--report-only", "--out", out]) == 0
    with open(os.path.join(out, "study.json")) as f:
        assert [r["run"] for r in json.load(f)["chains"]] == ["tiny", "tiny+place-cup-on-saucer=tiny-rim"]
    assert main(["study", str(path), "--runs", "tiny+hold3", "--report-only", "--out", out]) == 2
    assert "unknown chains runs ['tiny+hold3']; the config has tiny, tiny+oracle" in capsys.readouterr().err


def test_a_swapped_in_variant_alone_trains_only_the_policies_its_chains_run_needs(tmp_path):
    """In a fresh folder, --variants V trains the checkpoints that the run swapping V in chains
    around it (its other sub-tasks' policies) and not those V replaces, evaluates none of them,
    and chains."""
    from acpl.cli import main

    path, out = tmp_path / "chained.json", str(tmp_path / "study")
    path.write_text(json.dumps({**CHAINED, "chains": {**CHAINED["chains"], "runs": CHAINED["chains"]["runs"][3:]}}))
    assert main(["study", str(path), "--variants", "tiny-rim", "--out", out]) == 0
    ck = os.path.join(out, "checkpoints")
    assert os.path.isfile(os.path.join(ck, "tiny", "rotate-grasp-cup", "s0", "config.json"))
    assert not os.path.exists(os.path.join(ck, "tiny", "place-cup-on-saucer"))  # swapped out: not trained
    assert not os.path.exists(os.path.join(out, "cells", "tiny"))  # brought along, not evaluated
    with open(os.path.join(out, "study.json")) as f:
        assert [r["run"] for r in json.load(f)["chains"]] == ["tiny+place-cup-on-saucer=tiny-rim"]


def test_a_chained_episode_is_drawn_with_its_sub_task_and_progress(chained_study, tmp_path, capsys):
    """acpl render --composition: one frame per executed step (and a second holding the
    last), each captioned on a dark band; the study's checkpoints by a {task} pattern."""
    import imageio.v3 as iio

    from acpl.chain import Handover
    from acpl.cli import main
    from acpl.errors import InputError
    from acpl.render import render_chain

    out, _, _ = chained_study
    pattern = os.path.join(out, "checkpoints", "tiny", "{task}", "s0")
    video = str(tmp_path / "chain.mp4")
    r = render_chain("cup-rearrangement", "ood", 1000, pattern, video)
    frames = iio.imread(video, index=None)
    executed = sum(len(p) for _, p in r["progress"])
    assert executed >= 1 and len(frames) == executed + 10  # and a second (10 frames) on the result
    assert frames[0][:30].mean() < 0.6 * frames[0][40:].mean()  # the caption's band
    assert main(["render", "--composition", "cup-rearrangement", "--checkpoints", pattern, "--out",
                 str(tmp_path / "c.gif"), "--split", "ood", "--seed", "1000", "--hold", "8"]) == 0
    assert os.path.getsize(tmp_path / "c.gif") > 0
    r = render_chain("cup-rearrangement", "ood", 1000, pattern, str(tmp_path / "done.gif"), handover=Handover("done"))
    assert r["done_signal"] and all(0.0 <= p <= 1.0 for _, seg in r["done_signal"] for p in seg)
    assert main(["render", "pick-spoon", "--composition", "cup-rearrangement", "--checkpoints", pattern]) == 2
    assert "give --checkpoints and --out, and no task" in capsys.readouterr().err
    assert main(["render", "pick-spoon", "--hold", "8", "--out", str(tmp_path / "d.gif")]) == 2
    assert "with --composition" in capsys.readouterr().err
    assert main(["render", "pick-spoon", "--delay", "0", "--out", str(tmp_path / "d.gif")]) == 2  # 0 is given too
    assert "with --composition" in capsys.readouterr().err
    with pytest.raises(InputError, match="must end in .mp4 or .gif"):
        render_chain("cup-rearrangement", "ood", 1000, pattern, str(tmp_path / "c.avi"))


def test_transfer_table_sets_each_row_beside_the_same_policies_in_the_nominal_setting(tmp_path):
    from acpl.study import plot_base_speed, transfer_markdown

    cfg = StudyConfig([Variant("plain"), Variant("held-out", checkpoints="plain", instances=2),
                       Variant("moving", checkpoints="plain", base_speed=0.05, splits=("ood",))],
                      tasks=("pour-tea",)).validate()
    base = {"variant": "plain", "frame": "oriented", "task": "pour-tea", "split": "ood", "successes": 3, "episodes": 4,
            "success_rate": 0.75, "ci_low": 0.3, "ci_high": 0.95, "per_seed": {"0": 0.5, "1": 1.0}}
    inst = {**base, "variant": "held-out", "successes": 1, "episodes": 2, "success_rate": 0.5, "per_seed": {"0": 0.5},
            "instances": {"1": {"successes": 1, "episodes": 1, "objects": {}}, "2": {"successes": 0, "episodes": 1, "objects": {}}}}
    moving = {**base, "variant": "moving", "successes": 0, "episodes": 4, "success_rate": 0.0, "ci_low": 0.0}
    summary = {"config": cfg.to_json(), "rows": [base, inst, moving]}
    lines = transfer_markdown(summary).splitlines()
    assert len(lines) == 4  # the nominal row itself is not a transfer row
    # the nominal reference is pooled on the row's seeds only (seed 0: 1 of 2), so half of it is kept
    assert lines[2].startswith("| held-out | oriented | pour-tea | OOD | 2 held-out instances | 50% [")
    assert "(1/2) | 50% [" in lines[2] and "| 100% | 1: 1/1, 2: 0/1 |" in lines[2]
    assert "| base at 5 cm/s | 0% [" in lines[3] and "(3/4) | 0% | — |" in lines[3]
    assert plot_base_speed(summary, str(tmp_path / "speed.png")) and (tmp_path / "speed.png").stat().st_size > 1000
    assert not plot_base_speed({"config": cfg.to_json(), "rows": [base, inst]}, str(tmp_path / "none.png"))
    assert cfg.variants[2].splits_in(cfg) == ["ood"]
    with pytest.raises(StudyConfigError, match="unknown splits"):
        Variant("x", splits=("test",)).validate()


def _ood_row(name: str, frame: str, k: int) -> dict:
    """A pooled study row of ``k`` successes in 4 OOD episodes of place-cup-on-saucer (one seed)."""
    return {"variant": name, "frame": frame, "task": "place-cup-on-saucer", "split": "ood", "successes": k,
            "episodes": 4, "success_rate": k / 4, "ci_low": 0.0, "ci_high": 1.0, "per_seed": {"0": k / 4}}


def test_fig3_table_sets_each_training_set_beside_the_same_settings_rotated_in_place(tmp_path):
    from acpl.study import fig3_groups, fig3_markdown, plot_fig3

    slow = {"steps": 7}
    cfg = StudyConfig([Variant("plain"), Variant("spread", demos_split="spread-any"),
                       Variant("glob", frame="global"), Variant("glob-fixed", frame="global", demos_split="spread-fixed"),
                       Variant("orphan", demos_split="spread-fixed", policy=slow)],  # no rotated-in-place twin
                      tasks=("place-cup-on-saucer",)).validate()
    row = _ood_row
    summary = {"config": cfg.to_json(), "rows": [row("plain", "oriented", 4), row("spread", "oriented", 1),
                                                 row("glob", "global", 0), row("glob-fixed", "global", 3),
                                                 row("orphan", "oriented", 2)]}
    groups = {twin["name"]: sorted(sets) for twin, sets in fig3_groups(summary)}
    assert groups == {"plain": ["spread-any", "train"], "glob": ["spread-fixed", "train"]}
    lines = fig3_markdown(summary).splitlines()
    assert len(lines) == 4 and "orphan" not in fig3_markdown(summary)
    assert lines[2].startswith("| place-cup-on-saucer | OOD | global | 0% [") and "| — | spread, one yaw | glob, glob-fixed |" in lines[2]
    assert "| 100% [0%, 100%] (4/4; 100%) | — | 25% [" in lines[3] and lines[3].endswith("| rotated in place | plain, spread |")
    assert plot_fig3(summary, str(tmp_path / "fig3.png")) and (tmp_path / "fig3.png").stat().st_size > 1000
    assert not plot_fig3({"config": cfg.to_json(), "rows": [row("plain", "oriented", 4)]}, str(tmp_path / "none.png"))


def test_fig6b_curves_set_each_number_of_demonstrations_beside_the_study_s_own(tmp_path):
    from acpl.study import fig6b_markdown, groups_along, plot_fig6b

    cfg = StudyConfig([Variant("plain"), Variant("three", demos=3), Variant("thirty", demos=30),
                       Variant("glob", frame="global"), Variant("glob-3", frame="global", demos=3),
                       Variant("lone", frame="end-effector", demos=3)],  # no twin at the study's number
                      tasks=("place-cup-on-saucer",), demos=10).validate()
    row = _ood_row
    summary = {"config": cfg.to_json(), "rows": [row("plain", "oriented", 3), row("three", "oriented", 1),
                                                 row("thirty", "oriented", 4), row("glob", "global", 0),
                                                 row("lone", "end-effector", 2)]}
    assert {ref["name"]: sorted(c) for ref, c in groups_along(summary, "demos", 10)} == \
        {"plain": [3, 10, 30], "glob": [3, 10]}
    lines = fig6b_markdown(summary).splitlines()
    assert lines[0].startswith("| sub-task | split | frame | 3 demonstrations | 10 demonstrations | 30 demonstrations |")
    assert len(lines) == 3  # glob-3 has no cell, so the global frame has one point: no curve
    assert lines[2].startswith("| place-cup-on-saucer | OOD | oriented | 25% [0%, 100%] (1/4) | 75% [")
    assert lines[2].endswith("| three, plain, thirty |")
    assert plot_fig6b(summary, str(tmp_path / "fig6b.png")) and (tmp_path / "fig6b.png").stat().st_size > 1000


def test_choosing_a_variant_that_reuses_checkpoints_trains_its_source_without_evaluating_it(tmp_path):
    from acpl.cli import main

    config = {"tasks": ["place-cup-on-saucer"], "seeds": [0], "episodes": 1, "demos": 2, "splits": ["ood"], "jobs": 1,
              "variants": [{"name": "base", "policy": TINY_POLICY},
                           {"name": "moving", "checkpoints": "base", "base_speed": 0.05}]}
    path = tmp_path / "study.json"
    path.write_text(json.dumps(config))
    out = str(tmp_path / "out")
    assert main(["study", str(path), "--variants", "moving", "--compositions", "none", "--out", out]) == 0
    assert os.path.isfile(os.path.join(out, "checkpoints", "base", "place-cup-on-saucer", "s0", "model.safetensors"))
    assert os.path.isfile(cell_path(out, "moving", "place-cup-on-saucer", 0, "ood"))
    assert not os.path.exists(os.path.join(out, "cells", "base"))  # the source was trained, not evaluated
    with open(cell_path(out, "moving", "place-cup-on-saucer", 0, "ood")) as f:
        cell = json.load(f)
    assert cell["base_speed"] == 0.05
    import torch

    assert cell["machine"]["torch"] == torch.__version__ and cell["machine"]["cores"] >= 1 and cell["machine"]["cpu"]
    with open(os.path.join(out, "checkpoints", "base", "place-cup-on-saucer", "s0", "history.json")) as f:
        assert json.load(f)["machine"] == cell["machine"]  # the training records where it ran too


def test_choosing_chains_runs_alone_trains_only_what_they_chain_and_evaluates_no_variant(tmp_path):
    """acpl study --runs R: R's chains, and the checkpoints they need trained, but no variant's
    cells (a config with many variants must not run them all) and no other run's chains."""
    from acpl.cli import main
    from acpl.study import chain_cell_path

    path = tmp_path / "study.json"
    path.write_text(json.dumps(CHAINED))
    out = str(tmp_path / "out")
    assert main(["study", str(path), "--runs", "tiny+oracle", "--compositions", "cup-rearrangement", "--out", out]) == 0
    assert os.path.isfile(chain_cell_path(out, "tiny+oracle", "cup-rearrangement", 0, "ood"))
    assert sorted(os.listdir(os.path.join(out, "chains"))) == ["tiny+oracle"]
    assert not os.path.exists(os.path.join(out, "cells"))  # trained for the chain, not evaluated
    assert sorted(os.listdir(os.path.join(out, "checkpoints"))) == ["tiny"]  # tiny-rim is not chained by this run
    # A training stopped part way leaves config.json (its snapshot) but no history.json: the next run
    # finishes it before chaining it, where it used to take the snapshot for a trained policy.
    ck = os.path.join(out, "checkpoints", "tiny", "place-cup-on-saucer", "s0")
    os.remove(os.path.join(ck, "history.json"))
    os.remove(chain_cell_path(out, "tiny+oracle", "cup-rearrangement", 0, "ood"))
    assert os.path.isfile(os.path.join(ck, "config.json"))
    assert main(["study", str(path), "--runs", "tiny+oracle", "--compositions", "cup-rearrangement", "--out", out]) == 0
    assert os.path.isfile(os.path.join(ck, "history.json"))
    assert os.path.isfile(chain_cell_path(out, "tiny+oracle", "cup-rearrangement", 0, "ood"))


def test_a_chains_run_is_named_by_its_hand_over():
    from acpl.study import ChainRun

    names = [ChainRun.from_json(d).name for d in ({"variant": "a"}, {"variant": "a", "hold": 8},
                                                  {"variant": "a", "handover": "oracle"},
                                                  {"variant": "a", "handover": "done", "hold": 8})]
    assert names == ["a", "a+hold8", "a+oracle", "a+done+hold8"]
    assert ChainRun.from_json({"variant": "a", "hold": 8, "swap": {"pour-tea": "b"}}).name == "a+hold8+pour-tea=b"
    seen = ChainRun.from_json({"variant": "a", "hold": 8, "perception": "aruco"})
    assert seen.name == "a+hold8+aruco" and seen.perception == "aruco"
    assert ChainRun.from_json({"variant": "a", "handover": "oracle", "perception": "aruco"}).name == "a+oracle+aruco"
    assert ChainRun.from_json({"variant": "a", "handover": "oracle", "swap": {"pour-tea": "b"}}).name == "a+oracle+pour-tea=b"
    with pytest.raises(StudyConfigError, match="unknown perception 'radar'; choose from truth, aruco"):
        ChainRun.from_json({"variant": "a", "perception": "radar"})
    for swap, match in (({"pour-tea": "c"}, "names no variant of the config: 'c'"),
                        ({"pour": "b"}, r"swaps unknown sub-tasks \['pour'\]"), (["b"], "swap must map")):
        cfg = {"variants": [{"name": "a"}, {"name": "b"}], "chains": {"runs": [{"variant": "a", "swap": swap}]}}
        with pytest.raises(StudyConfigError, match=match):
            StudyConfig.from_json(cfg).validate()
    paper = ChainRun.from_json({"variant": "a"}).rule()  # a run that names no hold or delay is the paper's rule
    assert (paper.hold, paper.delay, paper.margin) == (1, 0, 0.0)
    rest = ChainRun.from_json({"variant": "a", "hold": 8, "rest": 0.005, "swap": {"pour-tea": "b"}})
    assert rest.name == "a+hold8+rest5mm+pour-tea=b" and rest.rule().rest == 0.005
    delay = ChainRun.from_json({"variant": "a", "hold": 8, "delay": 16})
    assert delay.name == "a+hold8+delay16" and delay.rule().delay == 16
    margin = ChainRun.from_json({"variant": "a", "hold": 8, "margin": 0.05, "delay": 16})
    assert margin.name == "a+hold8+margin0.05+delay16" and margin.rule().margin == 0.05
    assert not margin.rule().repose  # a run that names no repose keeps the arm as the last sub-task left it
    repose = ChainRun.from_json({"variant": "a", "hold": 8, "delay": 16, "repose": True})
    assert repose.name == "a+hold8+delay16+repose" and repose.rule().repose is True
    with pytest.raises(StudyConfigError, match="hand-over repose must be true or false, got 'yes'"):
        ChainRun.from_json({"variant": "a", "repose": "yes"}).rule()
    assert not margin.rule().lift  # nor one that names no lift
    lift = ChainRun.from_json({"variant": "a", "hold": 8, "delay": 16, "repose": True, "lift": True})
    assert lift.name == "a+hold8+delay16+repose+lift" and lift.rule().lift is True
    assert ChainRun.from_json({"variant": "a", "handover": "oracle", "lift": True}).name == "a+oracle+lift"
    with pytest.raises(StudyConfigError, match="hand-over lift must be true or false, got 'up'"):
        ChainRun.from_json({"variant": "a", "lift": "up"}).rule()
    with pytest.raises(StudyConfigError, match="chains run 'a\\+rest-1000mm': hand-over rest must be a distance"):
        ChainRun.from_json({"variant": "a", "rest": -1}).rule()


def test_cli_paired_writes_the_table_and_names_an_unknown_variant(tmp_path, capsys):
    from acpl.cli import main

    path = tmp_path / "study.json"
    path.write_text(json.dumps({"tasks": ["place-cup-on-saucer"], "seeds": [0], "variants": [{"name": "a"}, {"name": "b"}]}))
    out = tmp_path / "out"
    for name, outcomes in (("a", [True, True]), ("b", [False, True])):
        for split in ("ind", "ood"):
            _cell(cell_path(str(out), name, "place-cup-on-saucer", 0, split), 0, outcomes)
    assert main(["study", str(path), "--out", str(out), "--paired", "a", "b"]) == 0
    assert "| place-cup-on-saucer | IND | 0 | 2 | 100% | 50% | 1 | 1 | 0 | 0 | 1 |" in capsys.readouterr().out
    assert json.loads((out / "paired-a-vs-b.json").read_text())["rows"][1]["split"] == "ood"
    assert main(["study", str(path), "--out", str(out), "--paired", "a", "z"]) == 2
    assert "no variant 'z' in the study; choose from a, b" in capsys.readouterr().err
