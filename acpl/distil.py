"""One-step distillation of a rectified-flow policy (issue 13, docs/sampling).

A flow policy samples a chunk by integrating its velocity from noise ``z`` (t = 0)
to the chunk (t = 1); with few Euler steps the path bends and one step loses
success. The student starts as the teacher and learns, for the teacher's own
training states, to jump in one step to where the teacher's ``teacher_steps``-step
sample lands from the same noise: ``z + v_student(z, 0) = x_teacher(z)`` (the
distillation step of rectified flow, Liu et al. 2023), compared as the chunk is
used, clipped to the normalised range (:func:`clipped_loss`). The map from noise to
chunk is deterministic, so the student learns one function, not an average of
modes. The result is an ordinary flow checkpoint sampled in one step.
"""

from __future__ import annotations

import copy
import math
import os
import time
from dataclasses import asdict, dataclass

import torch

from acpl.compute import train_threads, use_threads
from acpl.data import Episode
from acpl.frames import ACTION_DIM
from acpl.jsonio import write_json
from acpl.policy import EMA, DiffusionPolicy, PolicyConfigError, _flow_sample, load, optimise, training_data
from acpl.progress import progress_bar


@dataclass
class DistilConfig:
    """Settings of a distillation run; :meth:`validate` refuses bad values."""

    steps: int = 500  # student updates (the teacher trains 3000: about 20% more training time)
    teacher_steps: int = 4  # Euler steps of the teacher's sample, the student's target
    lr: float = 1e-4  # the student starts from the teacher: a fine-tuning rate
    batch_size: int = 64
    ema_power: float = 0.75
    seed: int = 0

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> "DistilConfig":
        for key in ("steps", "teacher_steps", "batch_size"):
            if int(getattr(self, key)) < 1:
                raise PolicyConfigError(f"distillation {key} must be >= 1, got {getattr(self, key)}")
        if not self.lr > 0:
            raise PolicyConfigError(f"distillation lr must be > 0, got {self.lr}")
        return self


def clipped_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Squared error of a one-step chunk ``pred`` against the teacher's clipped sample,
    as the chunk will be used: clipped to [-1, 1]. Where the target sits on a bound
    (a constant dimension, a gripper command), overshooting past it costs nothing."""
    err = pred - target
    err = torch.where(target >= 1.0, err.clamp(max=0.0), err)
    err = torch.where(target <= -1.0, err.clamp(min=0.0), err)
    return err.square().mean()


def distil(teacher: str | DiffusionPolicy, dataset: str | list[Episode], out: str,
           cfg: DistilConfig | None = None, progress: bool = True, threads: int | None = None) -> dict:
    """Distil the flow policy ``teacher`` (a checkpoint folder or policy) into a one-step
    student written to ``out`` (a checkpoint like :func:`acpl.policy.train`'s, sampled
    with ``flow`` in 1 step). ``dataset``: the teacher's demonstrations; the student
    sees the teacher's training windows (the same held-out episodes stay out).
    Returns the history (losses, seconds)."""
    cfg = (cfg or DistilConfig()).validate()
    teacher = load(teacher) if isinstance(teacher, str) else teacher
    if teacher.cfg.objective != "flow":
        raise PolicyConfigError(f"distillation needs a flow teacher (sampler 'flow'), not {teacher.cfg.sampler!r}: "
                                f"a diffusion policy's sample is not a fixed function of its noise")
    use_threads(threads if threads is not None else train_threads())
    tcfg = teacher.cfg
    *_, s_aug, _ = training_data(dataset, tcfg)
    S = torch.as_tensor(teacher.state_norm.normalise(s_aug), dtype=torch.float32).flatten(1)

    student_cfg = copy.deepcopy(tcfg)
    student_cfg.inference_steps = 1
    student_cfg.extra = {**tcfg.extra, "distilled": {**asdict(cfg), "teacher_inference_steps": tcfg.inference_steps}}
    student = DiffusionPolicy(student_cfg, teacher.state_norm, teacher.action_norm)
    student.model.load_state_dict(teacher.model.state_dict())
    student.task, student.start_mode, student.arm = teacher.task, teacher.start_mode, teacher.arm
    student.progress_threshold = teacher.progress_threshold
    teacher_net = teacher.model.eval().requires_grad_(False)
    model = student.model.train()
    opt = torch.optim.AdamW(model.parameters(), lr=cfg.lr, weight_decay=tcfg.weight_decay)
    ema = EMA(model, cfg.ema_power)
    gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + 17)
    shape = (cfg.batch_size, tcfg.horizon, ACTION_DIM)
    t0_student = torch.zeros(cfg.batch_size)
    history: dict = {"step": [], "distil_loss": []}
    t0 = time.perf_counter()
    running = None
    bar = progress_bar(range(cfg.steps), desc="distil", enabled=progress)
    for step in bar:
        for group in opt.param_groups:
            group["lr"] = cfg.lr * 0.5 * (1.0 + math.cos(math.pi * step / cfg.steps))
        idx = torch.randint(0, len(S), (cfg.batch_size,), generator=gen)
        cond = S[idx]
        z = torch.randn(shape, generator=gen)
        with torch.no_grad():
            target = _flow_sample(teacher_net, z, cond, cfg.teacher_steps, tcfg.train_timesteps)
        loss = clipped_loss(z + model(z, t0_student, cond), target)
        running = optimise(opt, ema, model, loss, running)
        if step % 25 == 0 or step == cfg.steps - 1:
            history["step"].append(step)
            history["distil_loss"].append(float(loss.item()))
        bar.set_postfix(loss=f"{running:.4f}")
    history["seconds"] = time.perf_counter() - t0
    history["final_loss"] = running
    student.model = ema.model
    student.save(out)
    write_json(os.path.join(out, "history.json"), history)  # last: a folder with it is complete
    return history
