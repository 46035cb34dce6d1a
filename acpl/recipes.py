"""Per-sub-task recipes: the policy settings a sub-task trains and runs with by default.

:class:`acpl.policy.PolicyConfig`'s defaults are one recipe for every sub-task (DDPM-50, 8 actions of each
chunk executed open loop). Where a sub-task measured better with other settings, at issue 12's standard
(3 training seeds, paired on the same starts, a rule written before its cells ran, confirmed on starts
that chose nothing), its recipe here names them, and ``acpl train`` applies them to every setting the
command line leaves alone (``--no-recipe``: PolicyConfig's defaults). A checkpoint stores the settings
it trained with, so evaluation and chains run it the same way without looking here again.

A recipe holds settings of how a policy learns and samples, never of what it sees: the state, the frame
and the demonstrations stay the same for every frame, and what a recording declares about its task
(``acpl.policy.DECLARED_BY``) stays the recording's. The paper's verbatim setting takes no recipe.

Study variants name their settings and take no recipe (``acpl.study``): a variant that measures a recipe
names it in full (``default-flow-mirror-2-ensemble`` for the teapot's push).
"""

from __future__ import annotations

from acpl.policy import PolicyConfig, PolicyConfigError

#: sub-task -> the PolicyConfig settings its recipe changes.
#:
#: ``rotate-grasp-teapot``: a rectified flow sampled in 2 Euler steps, a chunk predicted every step and the
#: executed action the mean of the chunks' predictions for it (ACT's temporal ensemble, m = 0.01), on its
#: declared mirror. Over starts 1000-1019 and 2000-2019, training seeds 0-2 (n = 120 a split): IND 120/120,
#: OOD 116/120 (97% [92, 99]), against DDPM-50 with 8 actions a chunk on the same mirrored demonstrations
#: 110/120 and 105/120 (paired 10/0 and 14/3); 2.8 ms a chunk on ONNX Runtime (docs/generalisation,
#: session 36; docs/sampling, session 29).
RECIPES: dict[str, dict] = {
    "rotate-grasp-teapot": {"sampler": "flow", "inference_steps": 2, "n_action_steps": 1, "temporal_ensemble": 0.01},
}


def recipe(task: str | None) -> dict:
    """The settings ``task``'s recipe changes (a copy); {} for a sub-task without one, or None (a
    recording that names no sub-task)."""
    return dict(RECIPES.get(task, {})) if task is not None else {}


def config_for(task: str | None, use_recipe: bool = True, **settings) -> PolicyConfig:
    """The PolicyConfig of ``task``'s policy: ``settings`` over its recipe (with ``use_recipe``) over
    PolicyConfig's defaults. A setting PolicyConfig does not have is a PolicyConfigError naming it."""
    PolicyConfig.check_names(settings)
    return PolicyConfig(**{**(recipe(task) if use_recipe else {}), **settings})


def describe(task: str | None) -> str:
    """One line naming ``task``'s recipe, or that it has none."""
    r = recipe(task)
    if not r:
        return f"{task}: no recipe (PolicyConfig's defaults)"
    return f"{task}'s recipe: " + ", ".join(f"{k}={v}" for k, v in r.items())


def _check() -> None:
    """Every recipe names real sub-tasks and valid settings (run on import: a bad table is a bug here)."""
    from acpl.sim.tasks import TASKS

    for task in RECIPES:
        if task not in TASKS:
            raise PolicyConfigError(f"recipe for unknown sub-task {task!r}; sub-tasks: {', '.join(TASKS)}")
        config_for(task)


_check()
