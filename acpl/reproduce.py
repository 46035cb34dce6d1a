"""``acpl reproduce``: collect, train every frame, evaluate IND and OOD, write the report.

A cell is a frame, started with the approach to the sub-task's pre-pose (acpl's
default), or ``paper``: Algorithm 1's frame with the tool starting at home, the
paper's setting verbatim (see ``SETTINGS``).

Layout of ``--out DIR``::

    data/TASK/                       the 10 training demonstrations (zarr + summary.json), approach start
    data-home/TASK/                  the same seeds started at home (for the ``paper`` cells)
    checkpoints/TASK/FRAME/          one policy per sub-task and frame (reused on rerun)
    results/TASK/FRAME/SPLIT.json    evaluation of each cell (reused on rerun)
    results/compositions/NAME/FRAME/SPLIT.json   chained compositions (Table 2)
    table1.json  table2.json  report.md  fig3_*.png  fig8_failures.png
    timings.json                     seconds of every stage measured here, by this run or an earlier one

Every stage skips work whose output already exists, so an interrupted run resumes.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, replace

from acpl import frames as F
from acpl.compute import run_parallel, usable_cores
from acpl.errors import InputError
from acpl.jsonio import write_json
from acpl.progress import progress_bar
from acpl.sim.tasks import EVAL_SEED, TASKS

#: The paper's Table 2 (real robot, 11 trials): (IND, OOD) per frame; state dims 16 / 19 / 19.
PAPER_TABLE2 = {
    "cup-rearrangement": {"oriented": (0.818, 0.818), "global": (0.364, 0.0), "end-effector": (0.455, 0.0)},
    "utilise-teapot": {"oriented": (0.818, 0.633), "global": (0.455, 0.0), "end-effector": (0.182, 0.091)},
    "add-sugar": {"oriented": (0.722, 0.722), "global": (0.636, 0.0), "end-effector": (0.091, 0.091)},
    "serve-tea": {"oriented": (0.818, 0.633), "global": (0.0, 0.0), "end-effector": (0.091, 0.091)},
}
#: Cells that are not a frame with the default start: name -> (frame, start mode).
PAPER_SETTING = "paper"
SETTINGS: dict[str, tuple[str, str]] = {PAPER_SETTING: ("oriented-alg1", "home")}
#: The paper's own practice where acpl's defaults differ: demonstrations drawn at random, two of ten held
#: out for the hand-over threshold, no restart from the loss plateau, a round affordance's turn kept in the
#: state, a frame that follows a grasped affordance, the one canonical grasp of a held object and no held
#: site in the state (its cells keep the start mode above).
PAPER_DEMO_SPREAD = "random"
PAPER_TRAINING = {"val_fraction": 0.2, "plateau_restarts": 0, "round_afford": False, "hold_frame": False,
                  "held_site": None, "tool_site": None}
DEFAULT_START = "approach"
#: The hand-over settings a Table 2 cell is measured and listed by, in the order of :func:`_handover_of`.
HANDOVER_KEYS = ("hold", "delay", "margin", "repose", "lift")


def cell_setting(name: str) -> tuple[str, str]:
    """(frame, start mode) of a plan's cell: a frame name (approach start) or ``paper``."""
    if name in SETTINGS:
        return SETTINGS[name]
    try:
        return F.check_frame(name), DEFAULT_START
    except ValueError:
        raise InputError(f"unknown frame {name!r}; choose one of {', '.join((*F.FRAMES, *SETTINGS))}") from None


def data_dir(out: str, task: str, start: str) -> str:
    return os.path.join(out, "data" if start == DEFAULT_START else f"data-{start}", task)


#: The paper's Table 1 (real robot, 10 demonstrations, 11 trials): IND, OOD success.
PAPER_TABLE1 = {
    "rotate-grasp-cup": {"oriented": (0.818, 0.818), "end-effector": (0.455, 0.455), "global": (0.455, 0.0)},
    "place-cup-on-saucer": {"oriented": (1.0, 1.0), "end-effector": (1.0, 1.0), "global": (0.091, 0.0)},
    "rotate-grasp-teapot": {"oriented": (0.909, 0.818), "end-effector": (0.273, 0.273), "global": (0.818, 0.0)},
    "pour-tea": {"oriented": (1.0, 0.818), "end-effector": (0.455, 0.273), "global": (0.545, 0.0)},
    "place-teapot": {"oriented": (0.909, 0.727), "end-effector": (0.545, 0.545), "global": (0.909, 0.0)},
    "pick-spoon": {"oriented": (0.818, 0.818), "end-effector": (0.455, 0.273), "global": (0.727, 0.0)},
    "stir-spoon": {"oriented": (0.909, 0.818), "end-effector": (0.182, 0.091), "global": (0.727, 0.0)},
}
for _table in (PAPER_TABLE1, PAPER_TABLE2):  # the paper's oriented numbers stand beside both oriented cells
    for _row in _table.values():
        _row[PAPER_SETTING] = _row["oriented"]


@dataclass
class Plan:
    tasks: tuple[str, ...]
    frames: tuple[str, ...]
    demos: int
    episodes: int
    steps: int
    # Fig. 6b: success against the number of demonstrations (empty: skipped).
    demo_counts: tuple[int, ...] = ()
    demo_task: str = "rotate-grasp-cup"
    demo_frames: tuple[str, ...] = ("oriented", "global")
    # Table 2: compositions chained by self-progress, per frame (those whose sub-tasks are all trained).
    compositions: tuple[str, ...] = ()
    composition_frames: tuple[str, ...] = ()  # empty: every frame of the plan
    # Fig. 8 perception ablation: the oriented policies with true poses against tracked ones in the loop
    # (ArUco, mesh registration on the simulator's masks, and the foundation models where their weights load).
    perception_ablation: bool = False
    perception_sources: tuple[str, ...] = ("truth", "aruco", "vision-oracle", "vision")
    jobs: int = 2  # cells run side by side, one process each (run(): --jobs, else one per usable core)
    threads: int | None = None  # torch threads for training (None: acpl.compute.train_threads)
    ray: str | None = None  # run the jobs as Ray tasks: "local" or a cluster's address (compute.run_parallel)


QUICK = Plan(("place-cup-on-saucer", "rotate-grasp-cup"), ("oriented", PAPER_SETTING, "global"), 10, 10, 3000,
             compositions=("cup-rearrangement",), composition_frames=("oriented", "global"))
FULL = Plan(tuple(TASKS), (*F.FRAMES, PAPER_SETTING), 10, 50, 3000,
            demo_counts=(1, 3, 5, 10, 20, 30), demo_frames=F.FRAMES,
            compositions=("cup-rearrangement", "utilise-teapot", "add-sugar", "serve-tea"), perception_ablation=True)
#: ``--fig6b`` adds this sweep to the quick plan (about 20 minutes more on 2 cores).
QUICK_FIG6B = (1, 3, 10, 20)


def run(args: argparse.Namespace) -> int:
    plan = FULL if getattr(args, "full", False) else QUICK
    if getattr(args, "fig6b", False) and not plan.demo_counts:
        plan = replace(plan, demo_counts=QUICK_FIG6B)
    # one single-threaded job per core: 2 on the 2-core machine the timings are from, 8 on an 8-core laptop
    plan = replace(plan, jobs=max(1, int(args.jobs)) if getattr(args, "jobs", None) else usable_cores())
    if getattr(args, "threads", None):
        plan = replace(plan, threads=int(args.threads))
    if getattr(args, "ray", None):
        plan = replace(plan, ray=args.ray)
    if getattr(args, "perception", False):
        plan = replace(plan, perception_ablation=True)
    if getattr(args, "tasks", None):
        unknown = [t for t in args.tasks if t not in TASKS]
        if unknown:
            raise InputError(f"unknown task(s) {', '.join(unknown)}; available: {', '.join(TASKS)}")
        plan = replace(plan, tasks=tuple(args.tasks))
    if getattr(args, "compositions", None):
        from acpl.chain import get_composition

        for name in args.compositions:
            get_composition(name)
        plan = replace(plan, compositions=tuple(args.compositions))
    if getattr(args, "frames", None):
        frames = tuple(f for f in args.frames if cell_setting(f))
        plan = replace(plan, frames=frames, composition_frames=tuple(f for f in plan.composition_frames if f in frames),
                       demo_frames=tuple(f for f in plan.demo_frames if f in frames))
    return reproduce(plan, args.out)


def _run_job(job: tuple) -> tuple[str, float]:
    """One job in a worker process: ``("train", data, policy_config_json, ck, threads)``,
    ``("eval", ck, task, split, episodes, path, perception)`` or
    ``("chain", ck_root, name, frame, split, episodes, path, settings)`` (``settings``: the hand-over's
    :data:`HANDOVER_KEYS`). Writes its checkpoint or JSON."""
    from acpl.compute import inference_threads, use_threads

    use_threads(inference_threads())  # batch 1 is as fast on one thread; cells run side by side
    t = time.perf_counter()
    if job[0] == "train":
        from acpl.policy import PolicyConfig, train

        _, data, cfg_json, ck, threads = job
        train(data, PolicyConfig.from_json(cfg_json), ck, progress=False, threads=threads)
        return f"train {os.path.basename(os.path.dirname(ck))}/{os.path.basename(ck)}", time.perf_counter() - t
    if job[0] == "eval":
        from acpl.evaluate import evaluate
        from acpl.policy import load

        _, ck, task, split, episodes, path, perception = job
        res = evaluate(load(ck), task, split, episodes, seed=EVAL_SEED, progress=False, perception=perception)
        key = f"eval {task}/{os.path.basename(ck)}/{split}" + ("" if perception == "truth" else f"/{perception}")
    else:
        from acpl.chain import Handover, evaluate_chain, load_chain

        _, ck_root, name, frame, split, episodes, path, settings = job
        res = evaluate_chain(name, load_chain(ck_root, name, frame), split, episodes, seed=EVAL_SEED, progress=False,
                             handover=Handover("progress", **dict(zip(HANDOVER_KEYS, settings))))
        res["frame"] = frame
        key = f"eval-task {name}/{frame}/{split}"
    write_json(path, res)
    return key, time.perf_counter() - t


class StageTimings(dict):
    """Stage name -> seconds, kept in ``path`` (written atomically after every stage), so that the report of a
    run that resumed still shows what each stage reused from an earlier run took when it ran."""

    def __init__(self, path: str):
        super().__init__()
        self.path = path
        if os.path.isfile(path):
            with open(path) as f:
                stored = json.load(f)
            if not isinstance(stored, dict) or not all(isinstance(v, (int, float)) for v in stored.values()):
                raise InputError(f"{path} is not a stage-timings file (stage name -> seconds); remove it to start afresh")
            self.update(stored)

    def __setitem__(self, stage: str, seconds: float) -> None:
        super().__setitem__(stage, float(seconds))
        write_json(self.path, dict(self))


def run_jobs(jobs: list[tuple], n_jobs: int, timings: dict, progress: bool = True, desc: str = "evaluate",
             ray: str | None = None) -> None:
    """Run independent jobs (:func:`_run_job`), ``n_jobs`` at a time (``compute.run_parallel``)."""
    where = "on Ray" if ray is not None else f"{n_jobs} at a time"
    for key, seconds in progress_bar(run_parallel(_run_job, jobs, n_jobs, ray), total=len(jobs),
                                     desc=f"{desc} ({where})", enabled=progress):
        timings[key] = seconds


def reproduce(plan: Plan, out: str, progress: bool = True) -> int:
    from acpl.collect import CANONICAL_GRASP, DEFAULT_SPREAD, collect
    from acpl.evaluate import start_state_coverage
    from acpl.data import load_store
    from acpl.policy import load
    from acpl.recipes import config_for

    t0 = time.perf_counter()
    timings = StageTimings(os.path.join(out, "timings.json"))
    for task in plan.tasks:
        for start in dict.fromkeys(cell_setting(c)[1] for c in plan.frames):
            data = data_dir(out, task, start)
            if not os.path.isfile(os.path.join(data, "summary.json")):
                t = time.perf_counter()
                spread = DEFAULT_SPREAD if start == DEFAULT_START else PAPER_DEMO_SPREAD
                grasps = {} if start == DEFAULT_START else CANONICAL_GRASP  # the paper's: one grasp
                collect(task, plan.demos, "train", 0, data, progress=progress, start=start, spread=spread, **grasps)
                timings[f"collect {task}" + ("" if start == DEFAULT_START else f" ({start} start)")] = time.perf_counter() - t
    # Trainings side by side, one thread each (faster in all than one after another on every core,
    # and no collapse when the cores are shared: acpl.compute); one process: the plan's threads.
    train_jobs = []
    for task in plan.tasks:
        for frame in plan.frames:
            ck = os.path.join(out, "checkpoints", task, frame)
            if not os.path.isfile(os.path.join(ck, "history.json")):
                cell_frame, start = cell_setting(frame)
                paper = PAPER_TRAINING if frame == PAPER_SETTING else {}
                # acpl's frames train with the sub-task's recipe (acpl.recipes); the paper's setting takes none
                cfg = config_for(task, use_recipe=frame != PAPER_SETTING, frame=cell_frame, steps=plan.steps, **paper)
                train_jobs.append(("train", data_dir(out, task, start), cfg.to_json(), ck,
                                   plan.threads or (1 if plan.jobs > 1 or plan.ray else None)))
    run_jobs(train_jobs, plan.jobs, timings, progress, desc="train", ray=plan.ray)
    jobs = [("eval", os.path.join(out, "checkpoints", task, frame), task, split, plan.episodes, path, "truth")
            for task in plan.tasks for frame in plan.frames for split in ("ind", "ood")
            if not os.path.isfile(path := os.path.join(out, "results", task, frame, f"{split}.json"))]
    run_jobs(jobs, plan.jobs, timings, progress, ray=plan.ray)
    rows = []
    for task in plan.tasks:
        for frame in plan.frames:
            data = data_dir(out, task, cell_setting(frame)[1])
            ck = os.path.join(out, "checkpoints", task, frame)
            policy = None
            for split in ("ind", "ood"):
                res_path = os.path.join(out, "results", task, frame, f"{split}.json")
                with open(res_path) as f:
                    res = json.load(f)
                if "rot_shift_deg" not in res.get("coverage", {}):  # why a cell fails: how far its starts extrapolate
                    policy = policy or load(ck)
                    res["coverage"] = start_state_coverage(policy, task, split, [e["seed"] for e in res["per_episode"]],
                                                           train_episodes=load_store(data))
                    write_json(res_path, res)
                rows.append({**{k: res[k] for k in ("task", "split", "episodes", "success_rate",
                                                    "ci_low", "ci_high", "failures", "coverage")}, "frame": frame,
                             "backend": res.get("backend")})
    write_json(os.path.join(out, "table1.json"), rows)
    demo_rows = demo_sweep(plan, out, timings, progress) if plan.demo_counts else []
    chain_rows = table2(plan, out, timings, progress) if plan.compositions else []
    perception_rows = perception_ablation(plan, out, timings, progress) if plan.perception_ablation else []
    from acpl.report import write_report

    write_report(out, rows, plan, PAPER_TABLE1, time.perf_counter() - t0, timings, demo_rows,
                 chain_rows=chain_rows, paper2=PAPER_TABLE2, perception_rows=perception_rows)
    print(f"report: {os.path.join(out, 'report.md')}")
    return 0


def perception_ablation(plan: Plan, out: str, timings: dict, progress: bool = True) -> list[dict]:
    """Fig. 8's perception ablation: each sub-task's oriented policy with the simulator's
    poses and with each tracker in the loop (results/TASK/oriented/SPLIT-SOURCE.json).
    ``vision`` runs only where the foundation models' weights load (see acpl.perception.models)."""
    from acpl.perception.models import weights_available

    sources = [s for s in plan.perception_sources if s != "vision" or weights_available()]
    if len(sources) < len(plan.perception_sources):
        print("perception ablation: vision skipped (no Grounding DINO / SAM / DINOv2 weights on this machine)")
    tasks = [t for t in plan.tasks if os.path.isfile(os.path.join(out, "checkpoints", t, "oriented", "config.json"))]
    name = lambda source, split: f"{split}.json" if source == "truth" else f"{split}-{source}.json"  # noqa: E731
    jobs = [("eval", os.path.join(out, "checkpoints", task, "oriented"), task, split, plan.episodes, path, source)
            for task in tasks for source in sources for split in ("ind", "ood")
            if not os.path.isfile(path := os.path.join(out, "results", task, "oriented", name(source, split)))]
    run_jobs(jobs, plan.jobs, timings, progress, desc="perception ablation", ray=plan.ray)
    rows = []
    for task in tasks:
        for source in sources:
            for split in ("ind", "ood"):
                with open(os.path.join(out, "results", task, "oriented", name(source, split))) as f:
                    res = json.load(f)
                rows.append({"task": task, "frame": f"oriented+{source}", "split": split,
                             **{k: res[k] for k in ("episodes", "success_rate", "ci_low", "ci_high", "failures")}})
    return rows


def table2(plan: Plan, out: str, timings: dict, progress: bool = True) -> list[dict]:
    """Table 2: each composition chained by self-progress, in each frame, IND and OOD: the
    paper's setting hands over by the paper's rule, every other frame by the default hold, delay, margin, repose and
    lift.
    Writes results/compositions/NAME/FRAME/SPLIT.json (reused on rerun) and table2.json."""
    from acpl.chain import PAPER_DELAY, PAPER_HOLD, Handover, get_composition
    from acpl.policy import NO_SITES, PolicyConfig, state_dim

    names = [n for n in plan.compositions if set(get_composition(n)) <= set(plan.tasks)]
    frames = plan.composition_frames or plan.frames
    path = lambda n, f, s: os.path.join(out, "results", "compositions", n, f, f"{s}.json")  # noqa: E731
    rule = lambda f: tuple(getattr(Handover(hold=PAPER_HOLD, delay=PAPER_DELAY) if f == PAPER_SETTING  # noqa: E731
                                   else Handover(), k) for k in HANDOVER_KEYS)
    jobs = [("chain", os.path.join(out, "checkpoints"), n, f, s, plan.episodes, path(n, f, s), rule(f))
            for n in names for f in frames for s in ("ind", "ood") if _chain_rule(path(n, f, s)) != rule(f)]
    run_jobs(jobs, plan.jobs, timings, progress, desc="compositions", ray=plan.ray)
    rows = []
    for n in names:
        for f in frames:
            for s in ("ind", "ood"):
                with open(path(n, f, s)) as fh:
                    res = json.load(fh)
                rows.append({"composition": n, "frame": f, "split": s, "state_dim": state_dim(PolicyConfig(frame=cell_setting(f)[0], **NO_SITES)),
                             **dict(zip(HANDOVER_KEYS, _handover_of(res))),
                             **{k: res[k] for k in ("episodes", "success_rate", "ci_low", "ci_high", "failures",
                                                    "reach_rate", "done_rate")}})
    write_json(os.path.join(out, "table2.json"), rows)
    return rows


def _handover_of(res: dict) -> tuple[int, int, float, bool, bool]:
    """The hand-over (:data:`HANDOVER_KEYS`) a chain result was measured with; a result that records none of
    them was measured by the paper's rule (written before they were stored), one with no lift without it."""
    from acpl.chain import PAPER_DELAY, PAPER_HOLD, PAPER_LIFT, PAPER_MARGIN, PAPER_REPOSE

    handover = res.get("handover", {})
    return (handover.get("hold", PAPER_HOLD), handover.get("delay", PAPER_DELAY),
            handover.get("margin", PAPER_MARGIN), handover.get("repose", PAPER_REPOSE),
            handover.get("lift", PAPER_LIFT))


def _chain_rule(path: str) -> tuple[int, int, float, bool, bool] | None:
    """The hand-over (:data:`HANDOVER_KEYS`) a stored Table 2 cell was measured with (None: no cell yet), so
    a cell of an older default is measured again rather than reused under the new one."""
    if not os.path.isfile(path):
        return None
    with open(path) as fh:
        return _handover_of(json.load(fh))


def demo_sweep(plan: Plan, out: str, timings: dict, progress: bool = True) -> list[dict]:
    """Fig. 6b: train on the first N demonstrations of one store (seeds 0..max N-1)
    and evaluate IND and OOD. Every demonstration trains (no validation split), so
    small N is not starved further; the progress threshold keeps its default."""
    from acpl.collect import collect
    from acpl.data import load_store
    from acpl.evaluate import evaluate
    from acpl.policy import load, train
    from acpl.recipes import config_for

    task, n_max = plan.demo_task, max(plan.demo_counts)
    data = os.path.join(out, "data_sweep", task)
    if not os.path.isfile(os.path.join(data, "summary.json")):
        t = time.perf_counter()
        # drawn at random: every cell trains on the first n, which an even spread of n_max would not cover
        collect(task, n_max, "train", 0, data, progress=progress, spread="random")
        timings[f"collect sweep {task}"] = time.perf_counter() - t
    episodes = [e for e in load_store(data) if e.attrs["success"]]
    rows = []
    for frame in plan.demo_frames:
        for n in plan.demo_counts:
            if n > len(episodes):
                raise RuntimeError(f"only {len(episodes)} successful demonstrations for the {n}-demo cell")
            ck = os.path.join(out, "checkpoints_sweep", task, frame, f"n{n:02d}")
            if not os.path.isfile(os.path.join(ck, "history.json")):
                t = time.perf_counter()
                train(episodes[:n], config_for(task, frame=frame, steps=plan.steps, val_fraction=0.0), ck,
                      progress=progress, threads=plan.threads)
                timings[f"train sweep {frame}/n{n}"] = time.perf_counter() - t
            for split in ("ind", "ood"):
                res_path = os.path.join(out, "results_sweep", task, frame, f"n{n:02d}_{split}.json")
                if not os.path.isfile(res_path):
                    t = time.perf_counter()
                    res = evaluate(load(ck), task, split, plan.episodes, seed=EVAL_SEED, progress=progress)
                    timings[f"eval sweep {frame}/n{n}/{split}"] = time.perf_counter() - t
                    write_json(res_path, res)
                with open(res_path) as f:
                    res = json.load(f)
                rows.append({"task": task, "frame": frame, "demos": n, "split": split,
                             **{k: res[k] for k in ("episodes", "success_rate", "ci_low", "ci_high")}})
    write_json(os.path.join(out, "fig6b.json"), rows)
    return rows
