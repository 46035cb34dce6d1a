"""The reproduction report: Table 1 in Markdown and JSON, and its figures."""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from acpl import frames as F  # noqa: E402


def _pct(x: float) -> str:
    return f"{100 * x:.0f}%"


def table1_markdown(rows: list[dict], paper: dict) -> str:
    cells = {(r["task"], r["frame"], r["split"]): r for r in rows}
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    frames = list(dict.fromkeys(r["frame"] for r in rows))
    lines = ["| sub-task | frame | IND (95% CI) | OOD (95% CI) | paper IND | paper OOD |", "|---|---|---|---|---|---|"]
    for task in tasks:
        for frame in frames:
            parts = []
            for split in ("ind", "ood"):
                r = cells.get((task, frame, split))
                parts.append("—" if r is None else
                             f"{_pct(r['success_rate'])} [{_pct(r['ci_low'])}, {_pct(r['ci_high'])}] (n={r['episodes']})")
            p = paper.get(task, {}).get(frame)
            pin, pood = ("—", "—") if p is None else (_pct(p[0]), _pct(p[1]))
            lines.append(f"| {task} | {frame} | {parts[0]} | {parts[1]} | {pin} | {pood} |")
    return "\n".join(lines)


def plot_failures(rows: list[dict], path: str) -> None:
    """Fig. 8 style: outcome classes per frame and split, summed over sub-tasks."""
    frames = list(dict.fromkeys(r["frame"] for r in rows))
    classes = ("success", "joint_limit", "out_of_distribution", "tracking_error")
    colours = ("#3a7d44", "#c0392b", "#e67e22", "#7f8c8d")
    fig, ax = plt.subplots(figsize=(1.8 + 1.4 * len(frames), 3.4))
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
            labels.append(f"{frame}\n{split}")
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


def write_report(out: str, rows: list[dict], plan, paper: dict, seconds: float, timings: dict) -> None:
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
        f"Wall time this run: {seconds / 60:.1f} min (stages reused from an earlier run take no time).",
        "",
        "## Table 1: sub-policy success (simulation) beside the paper's real-robot numbers",
        "",
        table1_markdown(rows, paper),
        "",
        "Intervals are 95% Wilson intervals. The paper evaluated 11 trials per cell on a real Franka.",
        "",
        "## Failure classes (Fig. 8)",
        "",
        "![failures](fig8_failures.png)",
        "",
        "## Demonstrations in each frame (Fig. 3)",
        "",
    ]
    lines += [f"![{os.path.basename(p)}]({os.path.basename(p)})" for p in figs3]
    if timings:
        lines += ["", "## Stage timings (s)", "", "| stage | seconds |", "|---|---|"]
        lines += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    with open(os.path.join(out, "report.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
