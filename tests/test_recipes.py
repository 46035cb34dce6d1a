"""Per-sub-task recipes: what they change, what overrides them, and that a trained checkpoint keeps them."""

import json
import os

import pytest
from test_policy import synthetic_episode

from acpl import recipes
from acpl.cli import main
from acpl.data import write_store
from acpl.policy import PolicyConfig, PolicyConfigError, load
from acpl.sim.tasks import TASKS

TEAPOT_PUSH = "rotate-grasp-teapot"


def test_the_teapot_push_samples_a_two_step_flow_every_step_and_other_sub_tasks_keep_the_defaults():
    cfg = recipes.config_for(TEAPOT_PUSH)
    assert (cfg.sampler, cfg.inference_steps, cfg.n_action_steps, cfg.temporal_ensemble) == ("flow", 2, 1, 0.01)
    assert cfg.objective == "flow"
    default = PolicyConfig()
    for task in TASKS:
        if task not in recipes.RECIPES:
            assert recipes.recipe(task) == {}
            assert recipes.config_for(task) == default, task
    assert recipes.recipe(None) == {} and recipes.recipe("a-robot's-own-task") == {}


def test_given_settings_override_the_recipe_and_no_recipe_gives_the_defaults():
    cfg = recipes.config_for(TEAPOT_PUSH, sampler="ddpm", frame="global", steps=7)
    assert (cfg.sampler, cfg.frame, cfg.steps, cfg.inference_steps, cfg.temporal_ensemble) == ("ddpm", "global", 7, 2, 0.01)
    assert recipes.config_for(TEAPOT_PUSH, use_recipe=False, steps=7) == PolicyConfig(steps=7)
    recipes.recipe(TEAPOT_PUSH)["sampler"] = "ddim"  # a copy: the table is not changed through it
    assert recipes.RECIPES[TEAPOT_PUSH]["sampler"] == "flow"


def test_an_unknown_setting_is_named():
    with pytest.raises(PolicyConfigError, match=r"unknown policy settings \['n_actions'\]"):
        recipes.config_for(TEAPOT_PUSH, n_actions=1)


def test_every_recipe_is_a_valid_config_of_a_real_sub_task():
    for task, settings in recipes.RECIPES.items():
        assert task in TASKS
        cfg = recipes.config_for(task)
        assert all(getattr(cfg, k) == v for k, v in settings.items())
    assert "no recipe" in recipes.describe("place-cup-on-saucer")
    assert recipes.describe(TEAPOT_PUSH).startswith(f"{TEAPOT_PUSH}'s recipe: sampler=flow")


def _store(tmp_path, task):
    data = str(tmp_path / "data")
    eps = [synthetic_episode(i) for i in range(2)]
    for ep in eps:
        ep["attrs"]["task"] = task
    write_store(data, eps, {"task": task})
    return data


def _policy_settings(ck):
    with open(os.path.join(ck, "config.json")) as f:
        p = json.load(f)["policy"]
    return p["sampler"], p["inference_steps"], p["n_action_steps"], p["temporal_ensemble"]


def test_acpl_train_stores_the_recorded_sub_task_s_recipe_and_the_flags_override_it(tmp_path, capsys):
    """A recording of the teapot's push trains with its recipe, which the checkpoint keeps (evaluation and
    chains read it from there); --sampler replaces one setting, --no-recipe all of them."""
    data = _store(tmp_path, TEAPOT_PUSH)
    ck = str(tmp_path / "ck")
    assert main(["train", data, "--steps", "2", "--plateau-restarts", "0", "--out", ck]) == 0
    out = capsys.readouterr().out
    assert f"{TEAPOT_PUSH}'s recipe: sampler=flow, inference_steps=2, n_action_steps=1, temporal_ensemble=0.01" in out
    assert _policy_settings(ck) == ("flow", 2, 1, 0.01)
    assert load(ck).cfg.objective == "flow"

    ck2 = str(tmp_path / "ck2")
    assert main(["train", data, "--steps", "2", "--plateau-restarts", "0", "--sampler", "ddpm", "--out", ck2]) == 0
    assert "(given here instead: sampler)" in capsys.readouterr().out
    assert _policy_settings(ck2) == ("ddpm", 2, 1, 0.01)

    ck3 = str(tmp_path / "ck3")
    assert main(["train", data, "--steps", "2", "--plateau-restarts", "0", "--no-recipe", "--out", ck3]) == 0
    assert "recipe" not in capsys.readouterr().out
    d = PolicyConfig()
    assert _policy_settings(ck3) == (d.sampler, d.inference_steps, d.n_action_steps, d.temporal_ensemble)


def test_acpl_train_on_a_sub_task_without_a_recipe_trains_the_defaults(tmp_path, capsys):
    data = _store(tmp_path, "place-cup-on-saucer")
    ck = str(tmp_path / "ck")
    assert main(["train", data, "--steps", "2", "--plateau-restarts", "0", "--n-action-steps", "4", "--out", ck]) == 0
    assert "recipe" not in capsys.readouterr().out
    d = PolicyConfig()
    assert _policy_settings(ck) == (d.sampler, d.inference_steps, 4, d.temporal_ensemble)
