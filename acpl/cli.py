"""The ``acpl`` command line: collect | render | export | train | eval | eval-task | meshes | bench | reproduce | study."""

from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen rendering; must precede `import mujoco`

from acpl.backend import BACKENDS, ENV as BACKEND_ENV  # noqa: E402
from acpl.chain import (COMPOSITION_SPLITS, COMPOSITIONS, DEFAULT_DELAY, DEFAULT_HOLD, DEFAULT_MARGIN,  # noqa: E402
                        HANDOVER_RULES, PAPER_DELAY, PAPER_HOLD)
from acpl.collect import DEFAULT_SPREAD, SPREADS  # noqa: E402
from acpl.errors import AcplError, InputError  # noqa: E402
from acpl.frames import FRAMES  # noqa: E402
from acpl.perception.sources import PERCEPTION  # noqa: E402
from acpl.policy import PolicyConfig  # noqa: E402
from acpl.sim.scene import ARM_GAINS, DEFAULT_ARM  # noqa: E402
from acpl.sim.tasks import EVAL_SEED, SPLITS, TASKS  # noqa: E402



class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows an option's default, unless it has none or its help already says it."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False or "default" in (action.help or ""):
            return action.help
        return super()._get_help_string(action)


def _count(text: str) -> int:
    """An argparse type: a whole number of at least 1 (episodes, steps, jobs, threads)."""
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {n}")
    return n


def _add_collect(sub) -> None:
    p = sub.add_parser("collect", help="record scripted demonstrations (world frame, zarr)")
    p.add_argument("task", choices=list(TASKS))
    p.add_argument("--episodes", type=_count, default=10)
    p.add_argument("--split", default="train", choices=SPLITS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--start", default="approach", choices=["approach", "home"],
                   help="approach: the robot moves to the sub-task's pre-pose before the demonstration "
                        "(default); home: the demonstration starts at home (the paper's setting)")
    _add_arm(p, "the arm's joint gains")
    p.add_argument("--spread", default=DEFAULT_SPREAD, choices=SPREADS,
                   help="start yaws: random draws (the paper's practice), even (one in each equal part of the range) "
                        "or ends (evenly spaced, the first and last at the range's two ends)")
    p.add_argument("--held-turn", type=float, nargs=2, metavar=("LOW", "HIGH"),
                   help="a sub-task that starts holding an object: its grasp turned in the fingers by LOW..HIGH "
                        "degrees about the fingers' axis, spread over the episodes (default: the sub-task's own "
                        "range, as a grasping policy hands it over: pour-tea -4..8; none: the canonical grasp)")
    p.add_argument("--held-depth", type=float, nargs=2, metavar=("LOW", "HIGH"),
                   help="and shifted LOW..HIGH mm towards the fingertips, a shallower grasp (default: the "
                        "sub-task's own, pour-tea and stir-spoon 0..15)")
    p.add_argument("--held-tilt", type=float, nargs=2, metavar=("LOW", "HIGH"),
                   help="and tilted LOW..HIGH degrees about the tool's x-axis, as a long handle that slid round "
                        "in the fingers sits (default: the sub-task's own, stir-spoon -8..20)")
    p.add_argument("--canonical-grasp", action="store_true",
                   help="every demonstration holds the object as the simulator puts it in the hand (the paper's)")
    p.add_argument("--out", required=True)


def _site(value: str) -> str | None:
    return None if value.lower() == "none" else value


def _add_arm(p, what: str) -> None:
    p.add_argument("--arm", default=DEFAULT_ARM, choices=list(ARM_GAINS),
                   help=f"{what}: kitchen (the kitchen_franka model's, default) or stiff "
                        "(twice its kp on joints 1-4)")


def _add_backend(p) -> None:
    p.add_argument("--backend", choices=BACKENDS,
                   help="where the policies' networks run (acpl.backend): onnx (ONNX Runtime, the onnx extra: a "
                        "network call 2-2.5x faster), jit (a TorchScript trace), eager (the module); default auto: "
                        "ACPL_BACKEND, else onnx where the extra is installed, else jit. Sets ACPL_BACKEND for this run and its workers")


def _add_handover(p) -> None:
    p.add_argument("--handover", default="progress", choices=HANDOVER_RULES,
                   help="progress: the sub-policy's predicted progress passes its threshold (the method); done: its "
                        "done detector says the sub-task is done (acpl fit-done); oracle: the simulator's success "
                        "check holds (a diagnostic: the sub-policies as chained)")
    p.add_argument("--hold", type=_count, default=None,
                   help=f"with --handover progress or done: executed actions in a row past the threshold (default "
                        f"{DEFAULT_HOLD}, one executed chunk; {PAPER_HOLD}: the paper's rule)")
    p.add_argument("--rest", type=float, default=None, metavar="M",
                   help="with --handover progress or done: also wait until the tool has come to rest, its last "
                        "--hold executed targets within M metres of each other's first with one gripper command "
                        "(default: no wait)")
    p.add_argument("--delay", type=int, default=None, metavar="K",
                   help="with --handover progress or done: once the hand-over's condition is met, run the sub-policy "
                        f"K more executed actions before handing over (default {DEFAULT_DELAY}, two executed chunks; "
                        f"{PAPER_DELAY} with --hold {PAPER_HOLD}: the paper's rule)")
    p.add_argument("--margin", type=float, default=None, metavar="P",
                   help="with --handover progress or done: once an executed action passes the threshold, the hold's "
                        f"following actions need only pass the threshold less P (hysteresis; default {DEFAULT_MARGIN:g}; "
                        f"none with --hold {PAPER_HOLD}, where it has nothing to act on)")
    p.add_argument("--repose", action=argparse.BooleanOptionalAction, default=None,
                   help="a sub-task after the first that starts with an empty gripper ends its approach with the arm, "
                        "moved in joint space, in the posture a start from home has there (where its demonstrations "
                        "begin) (default: off; measured in docs/chains, session 34)")
    p.add_argument("--lift", action=argparse.BooleanOptionalAction, default=None,
                   help="every hand-over's approach that starts below its sub-task's pre-pose first rises straight up "
                        "to its height, then moves there (default: on; off with --hold 1, the paper's rule; "
                        "docs/chains, session 38)")


def _handover(args):
    """The hand-over rule of ``--handover``, ``--hold``, ``--rest``, ``--delay``, ``--margin``, ``--repose`` and ``--lift``."""
    from acpl.chain import Handover

    return Handover(args.handover, args.hold, args.rest, args.delay, args.margin, args.repose, args.lift)


def _add_render(sub) -> None:
    p = sub.add_parser("render", help="draw a demonstration, a rollout or a chained composition to MP4/GIF, "
                                      "or to a 3-D rerun recording")
    p.add_argument("task", nargs="?", choices=list(TASKS), help="the sub-task (or give --composition)")
    p.add_argument("--composition", choices=list(COMPOSITIONS),
                   help="draw one chained episode of this composition from --checkpoints")
    p.add_argument("--checkpoints", help="with --composition: DIR/TASK/FRAME/ (reproduce's layout) or a pattern "
                                         "holding {task}, e.g. 'STUDY/checkpoints/VARIANT/{task}/s0'")
    p.add_argument("--frame", default="oriented", choices=FRAMES, help="with --composition and DIR: the frame's checkpoints")
    _add_handover(p)  # with --composition
    p.add_argument("--split", default="train", choices=SPLITS)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--policy", help="checkpoint folder: render a rollout instead of a demonstration")
    p.add_argument("--camera", default="scene", choices=["scene", "wrist"])
    p.add_argument("--start", default="approach", choices=["approach", "home"],
                   help="start mode of a demonstration (a rollout starts as its policy's demonstrations did)")
    _add_arm(p, "the arm's joint gains for a demonstration (a rollout uses its policy's)")
    p.add_argument("--out", help="file ending in .mp4 or .gif")
    p.add_argument("--rerun", metavar="FILE.rrd",
                   help="also (or only) log the frames, objects and predicted chunks over time for rerun's viewer "
                        "(needs pip install 'acpl[view]')")


def _add_export(sub) -> None:
    p = sub.add_parser("export", help="convert a dataset: acpl's zarr store <-> a LeRobot v3 folder")
    p.add_argument("dataset", help="a zarr store (collect's output) or a LeRobot v3 folder")
    p.add_argument("--format", default="lerobot", choices=["lerobot", "zarr"])
    p.add_argument("--robot-type", default="panda", help="LeRobot's robot_type in meta/info.json")
    p.add_argument("--out", required=True)


def _add_fit_done(sub) -> None:
    p = sub.add_parser("fit-done", help="fit a checkpoint's done detector (the 'done' hand-over's signal: whether "
                                        "its sub-task is done, from the state history without the clock)")
    p.add_argument("checkpoint", help="a checkpoint folder (acpl train's --out)")
    p.add_argument("dataset", help="the demonstrations it was trained on (a zarr store or a LeRobot v3 folder)")


def _add_train(sub) -> None:
    p = sub.add_parser("train", help="train a diffusion policy in a task frame")
    p.add_argument("dataset", help="a zarr store (collect's output) or a LeRobot v3 folder (acpl export's)")
    p.add_argument("--frame", default="oriented", choices=FRAMES)
    p.add_argument("--out", required=True)
    p.add_argument("--steps", type=_count, help=f"training steps (default: {PolicyConfig.steps})")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--recipe", action=argparse.BooleanOptionalAction, default=True,
                   help="apply the recorded sub-task's recipe (acpl.recipes: the teapot's push trains as a rectified "
                        "flow sampled in 2 steps with the temporal ensemble) to every setting not given here; "
                        "--no-recipe: PolicyConfig's defaults (default: --recipe)")
    p.add_argument("--sampler", choices=["ddpm", "ddim", "flow"],
                   help="ddpm/ddim: a diffusion policy (noise prediction); flow: a rectified flow sampled in "
                        f"--inference-steps Euler steps (default: the recipe's, else {PolicyConfig.sampler})")
    p.add_argument("--inference-steps", type=_count,
                   help=f"steps of ddim or flow sampling (default: the recipe's, else {PolicyConfig.inference_steps})")
    p.add_argument("--n-action-steps", type=_count,
                   help="actions executed from each chunk before the next is predicted "
                        f"(default: the recipe's, else {PolicyConfig.n_action_steps})")
    p.add_argument("--temporal-ensemble", type=float, metavar="M",
                   help="ACT's temporal ensemble with weights exp(-M i) over the chunks' predictions of an action "
                        "(0.01: ACT's; use with --n-action-steps 1) (default: the recipe's, else none)")
    p.add_argument("--clock", action=argparse.BooleanOptionalAction, default=PolicyConfig.clock,
                   help="the network also sees the seconds since the sub-task began")
    p.add_argument("--clock-warp", type=float, default=PolicyConfig.clock_warp,
                   help="the noisy copies' clocks run up to this much slower or faster (0.5: x0.67 to x1.5), so "
                        "the phase is read from the poses too (default: 0, none)")
    p.add_argument("--mirror", action=argparse.BooleanOptionalAction, default=PolicyConfig.mirror,
                   help="also learn every training window reflected through the frame's x-z plane (a task the same "
                        "in a mirror, such as a handle turned either way from facing; oriented frames only; "
                        "default: what the recording declares: the teapot's push)")
    p.add_argument("--lr", type=float, default=PolicyConfig.lr, help="peak learning rate")
    p.add_argument("--plateau-restarts", type=int, default=PolicyConfig.plateau_restarts,
                   help="times a run still on the loss plateau at 3/4 of its steps starts again from a new "
                        "initialisation (0: never)")
    p.add_argument("--round-afford", action=argparse.BooleanOptionalAction, default=PolicyConfig.round_afford,
                   help="the affordance is round about its z-axis (the tea set's saucer, cup rim and coaster): "
                        "the state shows its tilt, not its turn (default: what the recording declares, "
                        "written by acpl collect from the sub-task)")
    p.add_argument("--hold-frame", action=argparse.BooleanOptionalAction, default=PolicyConfig.hold_frame,
                   help="the frame stays where the affordance stood when the sub-task began (for an affordance "
                        "that rides in the hand, such as the spoon's handle; default: what the recording declares)")
    p.add_argument("--tool-site", default=PolicyConfig.tool_site, type=_site, metavar="OBJECT/SITE",
                   help="a site on the held object that the state shows and the actions target in place of the "
                        "grasp point, such as teapot/spout; none: the grasp point, the paper's (default: declared, "
                        "what the recording declares: pour-tea's spout)")
    p.add_argument("--held-site", default=PolicyConfig.held_site, type=_site, metavar="OBJECT/SITE",
                   help="a site on the held object whose pose the state shows beside the hand's, such as "
                        "spoon/bowl: how the object sits in the hand; none: not shown, the paper's (default: "
                        "declared, what the recording declares: stir-spoon's bowl)")
    p.add_argument("--threads", type=_count, help="torch CPU threads (default: OMP_NUM_THREADS, else half the cores, at most 4)")


def _add_eval(sub) -> None:
    p = sub.add_parser("eval", help="evaluate a checkpoint closed-loop")
    p.add_argument("checkpoint")
    p.add_argument("--task", choices=list(TASKS), help="sub-task (default: the one the checkpoint was trained on)")
    p.add_argument("--other-task", action="store_true",
                   help="allow --task to differ from the checkpoint's own sub-task (a transfer test)")
    p.add_argument("--split", default="ind", choices=SPLITS)
    p.add_argument("--episodes", type=_count, default=10)
    p.add_argument("--seed", type=int, default=EVAL_SEED)
    p.add_argument("--perception", default="truth", choices=list(PERCEPTION),
                   help="affordance frames from the simulator, ArUco stickers (aruco: the front camera; aruco-2cam: "
                        "it and the left one; aruco-3cam: also the right one), the foundation-model pipeline "
                        "(needs its weights), or mesh registration on the simulator's masks")
    p.add_argument("--sampler", choices=["ddpm", "ddim", "flow"], help="default: the checkpoint's")
    p.add_argument("--inference-steps", type=_count, help="ddim or flow steps (default: the checkpoint's)")
    p.add_argument("--temporal-ensemble", type=float, metavar="M",
                   help="ACT's temporal ensembling: predict a chunk every step and execute the mean of every chunk's "
                        "action for it, weights exp(-M i) from the oldest (ACT's M = 0.01; negative favours the newest). "
                        "Default: the checkpoint's (Diffusion Policy's 8 actions a chunk, no ensembling)")
    p.add_argument("--instances", type=_count, default=0,
                   help="run episode j on held-out object instance 1 + j %% N (other cups, teapots, spoons, "
                        "saucers, coasters; acpl.sim.instances) at the nominal evaluation's starts; per-instance "
                        "success in results.json (default: the nominal tea set)")
    p.add_argument("--moving-base", type=float, default=0.0, metavar="SPEED",
                   help="the robot's base sways in a figure of eight (5 cm sideways) at this peak speed in m/s "
                        "during every episode (acpl.sim.base; truth perception only)")
    p.add_argument("--base-compensation", action=argparse.BooleanOptionalAction, default=True,
                   help="with --moving-base: the arm's controller holds each step's target where it is in the room "
                        "and the loop carries a chunk's queued actions along with the base (its odometry)")
    p.add_argument("--threads", type=_count, help="torch CPU threads (default: OMP_NUM_THREADS, else 1)")
    _add_backend(p)
    p.add_argument("--out", required=True)


def _add_eval_task(sub) -> None:
    p = sub.add_parser("eval-task", help="evaluate a composition: sub-policies chained by self-progress")
    p.add_argument("composition", choices=list(COMPOSITIONS))
    p.add_argument("--checkpoints", required=True, help="folder laid out as DIR/TASK/FRAME/ (reproduce's checkpoints)")
    p.add_argument("--frame", default="oriented", choices=FRAMES)
    p.add_argument("--split", default="ind", choices=COMPOSITION_SPLITS)
    p.add_argument("--episodes", type=_count, default=10)
    p.add_argument("--seed", type=int, default=EVAL_SEED)
    _add_handover(p)
    p.add_argument("--perception", default="truth", choices=list(PERCEPTION),
                   help="where every sub-task's affordance frame comes from: the simulator's truth, or a tracker "
                        "following the composition's objects through the chain (acpl.perception.sources)")
    p.add_argument("--threads", type=_count, help="torch CPU threads (default: OMP_NUM_THREADS, else 1)")
    _add_backend(p)
    p.add_argument("--out", required=True)


def _add_meshes(sub) -> None:
    p = sub.add_parser("meshes", help="export the tea set's object meshes (object frames, metres) for registration")
    p.add_argument("--objects", nargs="+", metavar="NAME", help="default: the whole tea set")
    p.add_argument("--format", default="obj", choices=["obj", "stl", "glb"])
    p.add_argument("--instance", type=int, default=0,
                   help="object instance (acpl.sim.instances): 0 the nominal tea set, K >= 1 a held-out one")
    p.add_argument("--out", required=True, help="folder")


def _add_bench(sub) -> None:
    p = sub.add_parser("bench", help="benchmarks: perception (tracking rate, pose errors against truth)")
    p.add_argument("what", choices=["perception"])
    p.add_argument("--sources", nargs="+", default=["aruco", "vision-oracle", "vision"],
                   choices=["aruco", "vision-oracle", "vision"], help="trackers to measure")
    p.add_argument("--depth-noise", type=float, default=0.0,
                   help="vision: Gaussian depth noise, m of standard deviation at 1 m (grows with distance squared)")
    p.add_argument("--episodes", type=_count, default=2, help="scripted episodes per sub-task")
    p.add_argument("--tasks", nargs="+", metavar="TASK", choices=list(TASKS))
    p.add_argument("--out", required=True, help="JSON file")


def _add_reproduce(sub) -> None:
    p = sub.add_parser("reproduce", help="rerun the paper's experiments and write a report")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="2 sub-tasks x 3 frames and their composition, about 20 minutes on 2 cores (default)")
    mode.add_argument("--full", action="store_true", help="every cell, 50 episodes each; resumes")
    p.add_argument("--fig6b", action="store_true", help="add Fig. 6b (success vs number of demos) to --quick")
    p.add_argument("--jobs", type=_count, help="trainings and evaluations side by side, one process each "
                   "(default: one per usable core)")
    p.add_argument("--perception", "--aruco", action="store_true", dest="perception",
                   help="add the perception ablation (Fig. 8: ArUco and vision tracking in the loop) to --quick")
    p.add_argument("--tasks", nargs="+", metavar="TASK", choices=list(TASKS),
                   help="only these sub-tasks (default: the mode's)")
    p.add_argument("--frames", nargs="+", metavar="FRAME", choices=FRAMES, help="only these frames (default: the mode's)")
    p.add_argument("--compositions", nargs="+", metavar="NAME", choices=list(COMPOSITIONS),
                   help="Table 2 compositions to chain (those whose sub-tasks are all in the run)")
    p.add_argument("--threads", type=_count, help="torch CPU threads for training (default: OMP_NUM_THREADS, else half "
                                               "the cores, at most 4); evaluations take 1 each")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="run the jobs as Ray tasks: on a Ray started here (no ADDRESS; --jobs CPUs) or on the "
                        "cluster at ADDRESS ('auto', 'ray://HOST:10001'); needs pip install 'acpl[ray]'")
    _add_backend(p)
    p.add_argument("--out", default="runs/reproduce", help="report folder")


def _add_study(sub) -> None:
    p = sub.add_parser("study", help="measure variants (frame, start mode, policy settings) over training seeds")
    p.add_argument("config", help="study config JSON (see acpl.study)")
    p.add_argument("--seeds", type=int, nargs="+", help="only these training seeds (default: the config's)")
    p.add_argument("--episodes", type=_count, help="evaluation episodes per cell and split (default: the config's)")
    p.add_argument("--tasks", nargs="+", metavar="TASK", choices=list(TASKS), help="only these sub-tasks")
    p.add_argument("--variants", nargs="+", metavar="NAME", help="only these variants of the config")
    p.add_argument("--compositions", nargs="+", metavar="NAME", choices=list(COMPOSITIONS) + ["none"],
                   help="chains stage: only these compositions ('none': no chains; default: the config's whose "
                        "sub-tasks are all in the study)")
    p.add_argument("--runs", nargs="+", metavar="NAME",
                   help="chains stage: only these chains runs of the config, by name (default: with --variants, "
                        "the runs that chain a chosen variant; else all); the variants they chain come along for "
                        "their checkpoints (trained where missing, not evaluated, unless also given to --variants)")
    p.add_argument("--jobs", type=_count, help="cells side by side, one process each (default: the config's, 2)")
    p.add_argument("--report-only", action="store_true",
                   help="only pool the cells that exist into study.json, study.md and study.png (run nothing)")
    p.add_argument("--paired", nargs=2, metavar=("A", "B"),
                   help="compare variants A and B episode by episode (the same training seeds and evaluation "
                        "starts) into paired-A-vs-B.md and .json: both, only A, only B, neither, and the sign "
                        "test's p (runs nothing)")
    p.add_argument("--ray", nargs="?", const="local", metavar="ADDRESS",
                   help="run the jobs as Ray tasks: on a Ray started here (no ADDRESS; --jobs CPUs) or on the "
                        "cluster at ADDRESS ('auto', 'ray://HOST:10001'); needs pip install 'acpl[ray]'")
    _add_backend(p)
    p.add_argument("--out", required=True, help="study folder (resumes: existing cells are reused)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="acpl", description=__doc__, formatter_class=_HelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    for add in (_add_collect, _add_render, _add_export, _add_train, _add_fit_done, _add_eval, _add_eval_task, _add_meshes, _add_bench, _add_reproduce,
                _add_study):
        add(sub)
    for p in sub.choices.values():
        p.formatter_class = _HelpFormatter
        for action in p._actions:  # argparse prints no default for an option without help
            if action.help is None and action.default is not None and action.default is not False \
                    and action.option_strings:
                action.help = "default: %(default)s"
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if getattr(args, "backend", None):  # one backend for the run and every worker it starts
            os.environ[BACKEND_ENV] = args.backend
        return _COMMANDS[args.command](args)
    except (AcplError, OSError) as e:  # bad input or an unusable path: one line; anything else is a bug
        if isinstance(e, OSError) and e.filename is not None:
            e = f"cannot use {e.filename!r}: {e.strerror}"
        print(f"acpl {args.command}: error: {e}", file=sys.stderr)
        return 2


def _run_collect(args) -> int:
    from acpl.collect import collect
    from acpl.data import DECLARED

    given = {"held_turn": args.held_turn, "held_tilt": args.held_tilt, "held_depth": args.held_depth}
    if args.canonical_grasp and any(given.values()):
        raise InputError("--canonical-grasp holds every object one way; it cannot go with --held-turn, --held-tilt "
                         "or --held-depth")
    grasps = {k: (None if args.canonical_grasp else DECLARED) if r is None else tuple(r) for k, r in given.items()}
    print(json.dumps(collect(args.task, args.episodes, args.split, args.seed, args.out, start=args.start,
                             arm=args.arm, spread=args.spread, **grasps)))
    return 0


def _run_render(args) -> int:
    from acpl.errors import InputError
    from acpl.render import render, render_chain

    if args.composition is not None:
        if args.task is not None or args.policy is not None or args.checkpoints is None or args.out is None:
            raise InputError("--composition draws a chain: give --checkpoints and --out, and no task or --policy")
        r = render_chain(args.composition, args.split, args.seed, args.checkpoints, args.out, args.frame, args.camera,
                         handover=_handover(args))
        print(f"wrote {args.out}: {'success' if r['success'] else r['reason']} after {r['steps']} steps")
        return 0
    if args.handover != "progress" or any(v is not None for v in (args.hold, args.rest, args.delay, args.margin,
                                                                  args.repose, args.lift)):
        raise InputError("--handover, --hold, --rest, --delay, --margin, --repose and --lift choose how a chain hands over: "
                         "give them with --composition")
    if args.task is None:
        raise InputError("give a sub-task to draw, or --composition NAME --checkpoints DIR")
    render(args.task, args.split, args.seed, args.out, policy=args.policy, camera=args.camera, start=args.start,
           rerun=args.rerun, arm=args.arm)
    print(f"wrote {' and '.join(p for p in (args.out, args.rerun) if p)}")
    return 0


def _run_export(args) -> int:
    from acpl.datasets import export

    n = export(args.dataset, args.out, args.format, robot_type=args.robot_type)
    print(f"wrote {n} episodes to {args.out} ({args.format})")
    return 0


def _run_fit_done(args) -> int:
    from acpl.policy import fit_done

    det = fit_done(args.checkpoint, args.dataset)
    print(f"fitted the done detector ({det.cfg.steps} steps, final loss {det.final_loss:.4f}); in {args.checkpoint}")
    return 0


def _run_train(args) -> int:
    from acpl.datasets import load_episodes
    from acpl.frames import check_frame
    from acpl.policy import train
    from acpl.recipes import config_for, describe, recipe

    episodes = load_episodes(args.dataset)
    tasks = {e.attrs.get("task") for e in episodes}
    task = tasks.pop() if len(tasks) == 1 else None
    given = {k: getattr(args, k) for k in ("steps", "sampler", "inference_steps", "n_action_steps", "temporal_ensemble")
             if getattr(args, k) is not None}
    cfg = config_for(task, use_recipe=args.recipe, frame=check_frame(args.frame), seed=args.seed, clock=args.clock,
                     lr=args.lr, plateau_restarts=args.plateau_restarts, round_afford=args.round_afford,
                     hold_frame=args.hold_frame, tool_site=args.tool_site, clock_warp=args.clock_warp,
                     held_site=args.held_site, mirror=args.mirror, **given)
    if args.recipe and recipe(task):
        overridden = sorted(set(recipe(task)) & set(given))
        print(describe(task) + (f" (given here instead: {', '.join(overridden)})" if overridden else "")
              + "; --no-recipe for PolicyConfig's defaults")
    hist = train(episodes, cfg.validate(), args.out, threads=args.threads)
    done = cfg.steps - hist["resumed_at"]
    if done == 0:
        print(f"already trained ({cfg.steps} steps), nothing to do; checkpoint in {args.out}")
    else:
        resumed = f" (resumed at step {hist['resumed_at']})" if hist["resumed_at"] else ""
        print(f"trained {done} steps{resumed}; final loss {hist['final_loss']:.4f} (smoothed, as the bar "
              f"shows); checkpoint in {args.out}")
        if hist.get("plateau"):
            from acpl.policy import PLATEAU_LOSS

            print(f"warning: the loss stayed at {hist['final_loss']:.3f}, above {PLATEAU_LOSS} where converged runs "
                  "end: this run is likely stuck on the loss plateau and will fail; train again with --plateau-restarts 1 "
                  "(a new initialisation if the loss is still high at 3/4 of the steps) or another --seed", file=sys.stderr)
    return 0


def _run_eval(args) -> int:
    from acpl.compute import inference_threads, use_threads
    from acpl.evaluate import evaluate_checkpoint

    use_threads(args.threads or inference_threads())
    res = evaluate_checkpoint(args.checkpoint, args.split, args.episodes, args.seed, args.out, task=args.task,
                              other_task=args.other_task, perception=args.perception, sampler=args.sampler, inference_steps=args.inference_steps,
                              instances=args.instances, base_speed=args.moving_base,
                              base_compensation=args.base_compensation, temporal_ensemble=args.temporal_ensemble)
    print(f"success {res['success_rate']:.0%} [{res['ci_low']:.0%}, {res['ci_high']:.0%}] "
          f"failures {res['failures']}; wrote {os.path.join(args.out, 'results.json')}")
    if args.instances:
        print("per instance: " + ", ".join(f"{k} {v['successes']}/{v['episodes']}" for k, v in res["instances"].items()))
    return 0


def _run_eval_task(args) -> int:
    from acpl.chain import evaluate_chain, get_composition, load_chain
    from acpl.compute import inference_threads, use_threads
    from acpl.frames import check_frame
    from acpl.jsonio import write_json

    use_threads(args.threads or inference_threads())
    get_composition(args.composition)
    policies = load_chain(args.checkpoints, args.composition, check_frame(args.frame))
    res = evaluate_chain(args.composition, policies, args.split, args.episodes, args.seed, handover=_handover(args),
                         perception=args.perception)
    res["frame"] = args.frame
    path = os.path.join(args.out, "results.json")
    write_json(path, res)
    reach = ", ".join(f"{t} {r:.0%}" for t, r in res["reach_rate"].items())
    print(f"success {res['success_rate']:.0%} [{res['ci_low']:.0%}, {res['ci_high']:.0%}] reached: {reach}; "
          f"failures {res['failures']}; wrote {path}")
    return 0


def _run_meshes(args) -> int:
    from acpl.perception.meshes import export_meshes
    from acpl.errors import InputError
    from acpl.sim.instances import instance_objects
    from acpl.sim.objects import TEA_SET
    from acpl.sim.world import World

    names = args.objects or list(TEA_SET)
    unknown = [n for n in names if n not in TEA_SET]
    if unknown:
        raise InputError(f"unknown objects {unknown}; the tea set has {', '.join(TEA_SET)}")
    world = World(instance_objects(names, args.instance))
    for body, path in export_meshes(world.model, world.bodies, args.out, args.format).items():
        print(f"{body}: {path}")
    return 0


def _run_bench(args) -> int:
    from acpl.perception.bench import run as bench_perception

    bench_perception(args.out, args.episodes, args.tasks, sources=tuple(args.sources), depth_noise=args.depth_noise)
    return 0


def _run_study(args) -> int:
    from dataclasses import replace

    from acpl.chain import get_composition
    from acpl.study import StudyConfigError, load_config, paired_markdown, report_paired, report_study, run_study, study_markdown, table1_variants

    cfg = load_config(args.config)
    if args.runs:
        unknown = [n for n in args.runs if n not in [r.name for r in cfg.chains.runs]]
        if unknown:
            raise StudyConfigError(f"unknown chains runs {unknown}; the config has {', '.join(r.name for r in cfg.chains.runs)}")
        if not args.variants:
            cfg = replace(cfg, chains=replace(cfg.chains, runs=tuple(r for r in cfg.chains.runs if r.name in args.runs)))
    if args.variants or args.runs:  # --runs alone: those runs, and only what they chain (trained, not evaluated)
        names = [v.name for v in cfg.variants]
        unknown = [n for n in args.variants or () if n not in names]
        if unknown:
            raise StudyConfigError(f"unknown variants {unknown}; the config has {', '.join(names)}")
        keep = set(args.variants or ())
        chosen = [v for v in cfg.variants if v.name in keep]
        # the sources of reused checkpoints come along to train what the chosen ones use, not to be evaluated
        needs: dict[str, set] = {}
        for v in chosen:
            if v.trained_as not in keep:
                needs.setdefault(v.trained_as, set()).update(v.cells(cfg))
        # a chains run that swaps in a chosen variant's policy runs, and (when chains run at all) the
        # variants it chains come along for their checkpoints
        chaining = args.compositions is None or any(c != "none" for c in args.compositions)
        runs = tuple(r for r in cfg.chains.runs if chaining and (r.name in args.runs if args.runs else
                                                                 keep & {r.variant, *r.swap.values()}))
        by_name = {v.name: v for v in cfg.variants}
        comps = cfg.chains.compositions if args.compositions is None else [c for c in args.compositions if c != "none"]
        for r in runs:  # only the sub-tasks each chains for it
            for comp in comps:
                for t in get_composition(comp):
                    if (name := r.variant_of(t)) not in keep:
                        needs.setdefault(name, set()).update(c for c in by_name[name].cells(cfg) if c[0] == t)
        variants = [v if v.name in keep else replace(v, tasks=tuple(sorted({t for t, _ in needs[v.name]})),
                                                     seeds=tuple(sorted({s for _, s in needs[v.name]})), splits=())
                    for v in cfg.variants if v.name in keep or v.name in needs]
        keep |= set(needs)
        cfg = replace(cfg, variants=variants,
                      table1={col: kept for col, names in cfg.table1.items()
                              if (kept := [n for n in table1_variants(names) if n in keep])},
                      chains=replace(cfg.chains, runs=runs))
    if args.compositions is not None:
        cfg = replace(cfg, chains=replace(cfg.chains, compositions=tuple(c for c in args.compositions if c != "none")))
    if args.seeds is not None:
        cfg = replace(cfg, seeds=tuple(args.seeds))
    for key in ("episodes", "jobs"):
        if getattr(args, key) is not None:
            cfg = replace(cfg, **{key: getattr(args, key)})
    if args.tasks:
        cfg = replace(cfg, tasks=tuple(args.tasks))
    if args.paired:
        a, b = args.paired
        print(paired_markdown(report_paired(cfg.validate(), args.out, a, b), a, b))
        return 0
    summary = report_study(cfg.validate(), args.out) if args.report_only else run_study(cfg.validate(), args.out, ray=args.ray)
    print(study_markdown(summary))
    return 0


def _run_reproduce(args) -> int:
    from acpl.reproduce import run

    return run(args)


#: command -> what runs it
_COMMANDS = {
    "collect": _run_collect,
    "render": _run_render,
    "export": _run_export,
    "train": _run_train,
    "fit-done": _run_fit_done,
    "eval": _run_eval,
    "eval-task": _run_eval_task,
    "meshes": _run_meshes,
    "bench": _run_bench,
    "study": _run_study,
    "reproduce": _run_reproduce,
}


if __name__ == "__main__":
    sys.exit(main())
