"""The reproduction report: Table 1 in Markdown and JSON, and its figures."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from acpl import frames as F  # noqa: E402
from acpl.jsonio import write_text  # noqa: E402


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def _split_cells(cells: dict, key: tuple) -> list[str]:
    """'rate [low, high] (n=N)' for the IND and OOD rows of ``cells[(*key, split)]``."""
    out = []
    for split in ("ind", "ood"):
        r = cells.get((*key, split))
        out.append("—" if r is None else f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}] (n={r['episodes']})")
    return out


def _paper_cells(paper: dict, name: str, frame: str) -> tuple[str, str]:
    p = paper.get(name, {}).get(frame)
    return ("—", "—") if p is None else (_pct(p[0]), _pct(p[1]))


def table1_markdown(rows: list[dict], paper: dict) -> str:
    cells = {(r["task"], r["frame"], r["split"]): r for r in rows}
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    frames = list(dict.fromkeys(r["frame"] for r in rows))
    lines = ["| sub-task | frame | IND (95% CI) | OOD (95% CI) | paper IND | paper OOD |", "|---|---|---|---|---|---|"]
    for task in tasks:
        for frame in frames:
            parts, (pin, pood) = _split_cells(cells, (task, frame)), _paper_cells(paper, task, frame)
            lines.append(f"| {task} | {frame} | {parts[0]} | {parts[1]} | {pin} | {pood} |")
    return "\n".join(lines)


def coverage_markdown(rows: list[dict]) -> str:
    lines = ["| sub-task | frame | split | success | tool rotation shift, median (max) | median max abs(state) "
             "| starts beyond 1.1 | dims most often beyond |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        c = r.get("coverage")
        if not c:
            continue
        dims = ", ".join(f"{k} ({v})" for k, v in c["dims_beyond"].items()) or "none"
        sh = c.get("rot_shift_deg") or []
        shift = f"{np.median(sh):.0f} deg ({np.max(sh):.0f})" if sh else "—"
        lines.append(f"| {r['task']} | {r['frame']} | {r['split']} | {_pct(r['success_rate'])} | {shift} | "
                     f"{c['median_max_abs']:.2f} | {_pct(c['fraction_beyond'])} | {dims} |")
    return "\n".join(lines)


def plot_failures(rows: list[dict], path: str) -> None:
    """Fig. 8 style: outcome classes per frame and split, summed over sub-tasks."""
    frames = list(dict.fromkeys(r["frame"] for r in rows))
    classes = ("success", "joint_limit", "out_of_distribution", "tracking_error")
    colours = ("#3a7d44", "#c0392b", "#e67e22", "#7f8c8d")
    bars = len({(r["frame"], r["split"]) for r in rows})
    fig, ax = plt.subplots(figsize=(2.4 + 0.9 * bars, 3.4))
    labels, x = [], 0
    for frame in frames:
        for split in ("ind", "ood"):
            sel = [r for r in rows if r["frame"] == frame and r["split"] == split]
            if not sel:
                continue
            n = sum(r["episodes"] for r in sel)
            counts = [sum(round(r["success_rate"] * r["episodes"]) for r in sel)]
            counts += [sum(r["failures"].get(c, 0) for r in sel) for c in classes[1:]]
            bottom = 0.0
            for c, k, col in zip(classes, counts, colours):
                ax.bar(x, k / n, bottom=bottom, color=col, label=c if x == 0 else None)
                bottom += k / n
            labels.append(f"{frame.replace('+', chr(10))}\n{split}")  # 'oriented+aruco' on two lines
            x += 1
    ax.set_xticks(range(len(labels)), labels, fontsize=7)
    ax.set_ylabel("fraction of episodes")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1, 1))
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_trajectories(data_dir: str, path: str, frames: tuple[str, ...] = F.FRAMES) -> None:
    """Fig. 3: the demonstrations' tool paths (x-y, metres) expressed in each frame,
    showing how relative frames concentrate the data."""
    from acpl.data import load_store

    eps = load_store(data_dir)
    fig, axes = plt.subplots(1, len(frames), figsize=(3.0 * len(frames), 3.0))
    for ax, frame in zip(np.atleast_1d(axes), frames):
        for ep in eps:
            T_frame = F.frame_pose(frame, ep.T_world_tool[None, :1], ep.T_world_afford[None, :1], ep.anchor(frame))
            if frame == "end-effector":  # the frame moves each step; use the start pose for the picture
                T_frame = ep.T_world_tool[0][None]
            p = (np.linalg.inv(T_frame[0]) @ np.c_[ep.T_world_tool[:, :3, 3], np.ones(len(ep))].T).T
            ax.plot(p[:, 0], p[:, 1], lw=1)
            ax.plot(p[-1, 0], p[-1, 1], "k.", ms=3)
        ax.set_title(frame, fontsize=9)
        ax.set_aspect("equal", "datalim")
        ax.tick_params(labelsize=6)
    fig.suptitle(f"demonstrations of {eps[0].attrs['task']} in each frame (x-y, m)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_losses(out: str, plan, path: str) -> bool:
    """Training and validation denoising loss of every trained policy (log scale)."""
    import json

    fig, axes = plt.subplots(1, len(plan.tasks), figsize=(4.2 * len(plan.tasks), 3.2), squeeze=False)
    found = False
    for ax, task in zip(axes[0], plan.tasks):
        for i, frame in enumerate(plan.frames):
            hp = os.path.join(out, "checkpoints", task, frame, "history.json")
            if not os.path.isfile(hp):
                continue
            with open(hp) as f:
                h = json.load(f)
            found = True
            ax.plot(h["step"], h["train_loss"], color=f"C{i}", lw=0.8, alpha=0.6, label=f"{frame} train")
            if h.get("val_step"):
                ax.plot(h["val_step"], h["val_loss"], color=f"C{i}", lw=1.8, ls="--", label=f"{frame} val")
        ax.set_yscale("log")
        ax.set_title(task, fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel("denoising loss")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return found


def plot_demo_sweep(rows: list[dict], path: str) -> None:
    """Fig. 6b: success against the number of demonstrations, per frame, IND and OOD."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2), sharey=True)
    for ax, split in zip(axes, ("ind", "ood")):
        for i, frame in enumerate(dict.fromkeys(r["frame"] for r in rows)):
            sel = sorted((r for r in rows if r["frame"] == frame and r["split"] == split), key=lambda r: r["demos"])
            n = [r["demos"] for r in sel]
            y = np.array([r["success_rate"] for r in sel])
            # Clip: the Wilson bound at 100% is 1 - 1e-16, which would be a negative bar.
            lo = np.maximum(0.0, y - np.array([r["ci_low"] for r in sel]))
            hi = np.maximum(0.0, np.array([r["ci_high"] for r in sel]) - y)
            ax.errorbar(n, y, yerr=[lo, hi], color=f"C{i}", marker="o", capsize=3, label=frame)
        ax.set_xscale("log")
        ax.set_xlabel("demonstrations")
        ax.set_title(split.upper(), fontsize=9)
    axes[0].set_ylabel("success rate")
    axes[0].set_ylim(-0.05, 1.05)
    axes[1].legend(fontsize=7)
    fig.suptitle(f"{rows[0]['task']}: success against number of demonstrations (95% Wilson)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _handover_cell(row: dict) -> str:
    """A Table 2 row's hand-over: its hold, ``+K`` for a delay of K executed actions, the margin
    below the threshold that the hold's later actions may pass, whether the next sub-task reposes and whether its
    approach lifts first."""
    delay, margin = row.get("delay", 0), row.get("margin", 0.0)
    return (f"{row.get('hold', 1)}" + (f" +{delay}" if delay else "") + (f", margin {margin:g}" if margin else "")
            + (", repose" if row.get("repose") else "") + (", lift" if row.get("lift") else ""))


def table2_markdown(rows: list[dict], paper: dict) -> str:
    """Compositions: state dimension, IND and OOD per frame, beside the paper's Table 2."""
    cells = {(r["composition"], r["frame"], r["split"]): r for r in rows}
    lines = ["| composition | frame | state dim | hand-over hold (+ delay, margin, repose, lift) | IND (95% CI) | OOD (95% CI) | paper IND | paper OOD "
             "| OOD sub-tasks done |",
             "|---|---|---|---|---|---|---|---|---|"]
    for name, frame in dict.fromkeys((r["composition"], r["frame"]) for r in rows):
        parts, (pin, pood) = _split_cells(cells, (name, frame)), _paper_cells(paper, name, frame)
        ood = cells.get((name, frame, "ood"))
        done = ", ".join(f"{t} {_pct(v)}" for t, v in ood["done_rate"].items()) if ood else "—"
        first = next(r for r in rows if r["composition"] == name and r["frame"] == frame)
        hold = "; ".join(sorted({_handover_cell(r) for r in rows if r["composition"] == name and r["frame"] == frame}))
        lines.append(f"| {name} | {frame} | {first['state_dim']} | {hold} | {parts[0]} | {parts[1]} | {pin} | {pood} "
                     f"| {done} |")
    return "\n".join(lines)


def _chain_section(chain_rows: list[dict], paper2: dict) -> list[str]:
    return ["", "## Table 2: compositions chained by self-progress", "",
            table2_markdown(chain_rows, paper2), "",
            "Each sub-policy hands over when its predicted progress passes the threshold stored with its",
            "checkpoint on `hand-over hold` executed actions in a row (after the first, the threshold less `margin`),",
            "then runs `+ delay` actions more: 8 +16, margin 0.05 (one executed chunk, then two more: acpl's default) or 1",
            "(the paper's rule, for the paper's setting); with `repose`, a sub-task after the first that starts with an",
            "empty gripper starts with the arm in the posture a start from home has (an option); with `lift`, each",
            "hand-over's approach first rises straight up to its pre-pose's height. A sub-task counts",
            "as done when its success predicate held during its segment.",
            "Failure classes name the sub-task where the chain stopped (see results/compositions/)."]


def _perception_section(out: str, perception_rows: list[dict]) -> list[str]:
    plot_failures(perception_rows, os.path.join(out, "fig8_perception.png"))
    lines = ["", "## Perception ablation (Fig. 8): true poses against tracked ones in the loop", "",
             "![perception](fig8_perception.png)", "",
             "| sub-task | source | split | success (95% CI) | joint_limit | out_of_distribution | tracking_error |",
             "|---|---|---|---|---|---|---|"]
    for r in perception_rows:
        f = r["failures"]
        lines.append(f"| {r['task']} | {r['frame'].split('+')[1]} | {r['split']} | {_pct(r['success_rate'])} "
                     f"[{_pct(r['ci_low'])}, {_pct(r['ci_high'])}] (n={r['episodes']}) | {f.get('joint_limit', 0)} | "
                     f"{f.get('out_of_distribution', 0)} | {f.get('tracking_error', 0)} |")
    return lines


def _demo_section(out: str, demo_rows: list[dict]) -> list[str]:
    plot_demo_sweep(demo_rows, os.path.join(out, "fig6b_demos.png"))
    lines = ["", "## Success against number of demonstrations (Fig. 6b)", "",
             "![demos](fig6b_demos.png)", "", "| frame | demos | IND | OOD |", "|---|---|---|---|"]
    cells = {(r["frame"], r["demos"], r["split"]): r["success_rate"] for r in demo_rows}
    for frame, n in dict.fromkeys((r["frame"], r["demos"]) for r in demo_rows):
        lines.append(f"| {frame} | {n} | {_pct(cells.get((frame, n, 'ind'), 0))} | {_pct(cells.get((frame, n, 'ood'), 0))} |")
    return lines


def _backends(rows: list[dict]) -> str:
    """The backends the rows' evaluations ran on, in order of appearance (cells from before session
    28 did not record theirs)."""
    names = dict.fromkeys(r.get("backend") or "not recorded" for r in rows)
    return ", ".join(names) or "none (no cells)"


def _sub_policy_section(out: str, rows: list[dict], plan, paper: dict, seconds: float) -> list[str]:
    """Table 1, the coverage table, Fig. 8 and Fig. 3 (with their figures written to ``out``)."""
    plot_failures(rows, os.path.join(out, "fig8_failures.png"))
    figs3 = []
    for task in plan.tasks:
        data = os.path.join(out, "data", task)
        if os.path.isdir(data):
            p = os.path.join(out, f"fig3_{task}.png")
            plot_trajectories(data, p)
            figs3.append(p)
    lines = [
        "# acpl reproduction report",
        "",
        f"Plan: sub-tasks {', '.join(plan.tasks)}; frames {', '.join(plan.frames)}; {plan.demos} demonstrations "
        f"(train split); {plan.steps} training steps; {plan.episodes} evaluation episodes per cell.",
        f"Wall time this run: {seconds / 60:.1f} min (stages reused from an earlier run take no time; the stage "
        "timings below are from the run that measured each).",
        f"Policy networks ran on: {_backends(rows)} (acpl.backend).",
        "",
        "## Table 1: sub-policy success (simulation) beside the paper's real-robot numbers",
        "",
        table1_markdown(rows, paper),
        "",
        "Intervals are 95% Wilson intervals. The paper evaluated 11 trials per cell on a real Franka.",
        "A frame's row starts every episode (demonstrations and evaluation alike) with the robot's scripted",
        "approach to the sub-task's pre-pose in front of the object, acpl's default; `paper` is the paper's",
        "setting verbatim: Algorithm 1's frame (`oriented-alg1`) with the tool starting at home.",
        "",
        "## Why cells fail: start-state coverage",
        "",
        "Tool rotation shift: the angle between an episode's starting tool rotation in the policy's frame and the",
        "nearest training start's. Max abs(state): the first state normalised with the training min-max (training",
        "data spans [-1, 1]); a value beyond 1.1 means the policy must extrapolate from its 10 demonstrations.",
        "",
        coverage_markdown(rows),
        "",
        "## Failure classes (Fig. 8)",
        "",
        "![failures](fig8_failures.png)",
        "",
        "## Demonstrations in each frame (Fig. 3)",
        "",
    ]
    return lines + [f"![{os.path.basename(p)}]({os.path.basename(p)})" for p in figs3]


def write_report(out: str, rows: list[dict], plan, paper: dict, seconds: float, timings: dict,
                 demo_rows: list[dict] | None = None, chain_rows: list[dict] | None = None,
                 paper2: dict | None = None, perception_rows: list[dict] | None = None) -> None:
    """``out/report.md`` and its figures: the sections whose rows were measured."""
    has_losses = plot_losses(out, plan, os.path.join(out, "fig_loss_curves.png"))
    lines = _sub_policy_section(out, rows, plan, paper, seconds)
    if chain_rows:
        lines += _chain_section(chain_rows, paper2 or {})
    if perception_rows:
        lines += _perception_section(out, perception_rows)
    if demo_rows:
        lines += _demo_section(out, demo_rows)
    if has_losses:
        lines += ["", "## Training and validation loss", "", "![losses](fig_loss_curves.png)"]
    if timings:
        lines += ["", "## Stage timings (s)", "", "| stage | seconds |", "|---|---|"]
        lines += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    write_text(os.path.join(out, "report.md"), "\n".join(lines) + "\n")
