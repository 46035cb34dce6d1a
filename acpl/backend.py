"""Where a policy's network runs when it samples: ONNX Runtime, a TorchScript trace, or the module.

A batch-1 action chunk is 4-50 calls of a 1.1 M-parameter U-Net whose 60-odd small ops cost
more in framework overhead than in arithmetic: ``benchmarks/bench_policy.py`` times a call and a
chunk on each backend (benchmarks/results/policy.md). Every backend takes and returns the
module's tensors, so the samplers do not know which one runs:

* ``"onnx"``: :class:`OnnxNetwork`, the module exported with :func:`torch.onnx.export` (a static
  graph per batch size) and run on ``torch.get_num_threads()`` threads. Needs the ``onnx`` extra
  (``pip install acpl[onnx]``: onnxruntime and onnxscript); its outputs equal the module's to
  about 1e-6, so sampled actions agree to that, not bit for bit;
* ``"jit"``: a TorchScript trace sharing the module's weights;
* ``"eager"``: the module itself;
* ``"auto"`` (the default): ``ACPL_BACKEND`` when it is set (one backend for a whole process and
  the workers it starts; ``--backend`` on ``acpl eval``, ``eval-task``, ``study`` and ``reproduce``
  sets it), else ``"onnx"`` where the extra is installed and ``"jit"`` where it is not.

Why ``auto`` became ONNX Runtime (docs/sampling, sessions 28-29): the trace and the module give the
same rollouts episode for episode, while ONNX Runtime's 1e-6 differences send about one OOD push in
ten down another trajectory, so the two are not paired episode for episode but must be equal in
success. A check written before its cells ran (the default's networks, 3 training seeds x 20 + 20
starts on each of the teapot's push, the cup's push, place-cup-on-saucer and the pour) found ONNX
Runtime at 52 / 46 against the trace's 52 / 50, 59 / 58 against 57 / 59, 60 / 60 and 60 / 60 on both:
no sub-task lost more than chance. The trace stays one name away (``--backend jit``).

A backend that cannot build a network (an export or a trace that fails) falls back to the next
one down (onnx -> jit -> eager), which is always right, and :func:`build` says which it built.
An exported graph holds a copy of the weights; :func:`weights_version` tells a caller that the
module changed in place since (an optimiser's step, an EMA update, ``load_state_dict``).
"""

from __future__ import annotations

import importlib.util
import logging
import os
import tempfile
import warnings
from typing import Callable

import numpy as np
import torch

from acpl.errors import InputError

BACKENDS = ("auto", "onnx", "jit", "eager")
#: the environment variable that chooses what ``auto`` means for a process and its workers
ENV = "ACPL_BACKEND"

Network = Callable[[torch.Tensor, torch.Tensor, torch.Tensor], torch.Tensor]


def check_backend(name: str) -> str:
    """``name`` if it is a backend, else an InputError naming the choices."""
    if name not in BACKENDS:
        raise InputError(f"backend {name!r} is not one of {', '.join(BACKENDS)}")
    return name


def onnx_available() -> bool:
    """Whether ONNX Runtime and the exporter's onnxscript are installed (the ``onnx`` extra)."""
    return all(importlib.util.find_spec(m) is not None for m in ("onnxruntime", "onnxscript"))


def env_backend() -> str | None:
    """``ACPL_BACKEND`` when set (and not ``auto``); an InputError names a bad value."""
    raw = os.environ.get(ENV, "").strip()
    if not raw:
        return None
    if raw not in BACKENDS:
        raise InputError(f"{ENV}={raw!r} is not one of {', '.join(BACKENDS)}")
    return None if raw == "auto" else raw


def resolve(name: str) -> str:
    """The backend ``name`` stands for here: ``auto`` becomes ``ACPL_BACKEND``, else onnx where the
    ``onnx`` extra is installed and jit where it is not."""
    check_backend(name)
    if name == "auto":
        name = env_backend() or ("onnx" if onnx_available() else "jit")
    if name == "onnx" and not onnx_available():
        raise InputError("backend 'onnx' needs onnxruntime and onnxscript (pip install 'acpl[onnx]'); "
                         "choose 'auto', 'jit' or 'eager' to run without them")
    return name


def weights_version(model: torch.nn.Module) -> int:
    """A number that grows whenever a parameter or buffer of ``model`` is changed in place."""
    return sum(t._version for t in model.parameters()) + sum(t._version for t in model.buffers())


class OnnxNetwork:
    """``model`` exported to ONNX at the shapes of ``example`` and run by ONNX Runtime.

    Called like the module, ``(x, t, cond) -> out`` on float32 tensors of the example's shapes.
    The graph holds the weights as they were when it was built."""

    INPUTS = ("x", "t", "cond")

    def __init__(self, model: torch.nn.Module, example: tuple[torch.Tensor, ...], threads: int | None = None):
        import onnxruntime as ort

        quiet = logging.getLogger("torch.onnx._internal.exporter._registration")
        level, was_training = quiet.level, model.training
        quiet.setLevel(logging.ERROR)  # "torchvision is not installed": its ops are not in this network
        model.eval()
        try:
            with tempfile.TemporaryDirectory() as tmp, warnings.catch_warnings():
                warnings.simplefilter("ignore")  # the exporter's own deprecation notices
                path = os.path.join(tmp, "network.onnx")
                torch.onnx.export(model, example, path, input_names=list(self.INPUTS), output_names=["out"],
                                  dynamo=True, verbose=False)
                options = ort.SessionOptions()
                options.intra_op_num_threads = threads or torch.get_num_threads()
                options.inter_op_num_threads = 1
                options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
                options.log_severity_level = 3  # errors only
                self.session = ort.InferenceSession(path, options, providers=["CPUExecutionProvider"])
        finally:
            quiet.setLevel(level)
            model.train(was_training)
        self.shapes = tuple(tuple(e.shape) for e in example)

    def __call__(self, x: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        feeds = {}
        for name, value, shape in zip(self.INPUTS, (x, t, cond), self.shapes):
            if tuple(value.shape) != shape:
                raise InputError(f"this exported network takes {name} of shape {shape}, got {tuple(value.shape)}")
            feeds[name] = np.ascontiguousarray(value.detach().numpy(), dtype=np.float32)
        return torch.from_numpy(self.session.run(None, feeds)[0])


def trace(model: torch.nn.Module, example: tuple[torch.Tensor, ...]) -> Network:
    """A TorchScript trace of ``model`` at the example's shapes, sharing its weights."""
    with warnings.catch_warnings():
        # GroupNorm's batch-size check becomes a constant of the trace: right for this batch size.
        # torch.jit.trace is deprecated; should it go, build falls back to the eager module.
        warnings.simplefilter("ignore", torch.jit.TracerWarning)
        warnings.simplefilter("ignore", DeprecationWarning)
        return torch.jit.trace(model.eval(), example, check_trace=False)


def build(model: torch.nn.Module, example: tuple[torch.Tensor, ...], backend: str = "auto") -> tuple[Network, str]:
    """The network to sample ``model`` with on ``backend``, and the backend it is (see the module's
    docstring: a backend that fails falls back to the next one down)."""
    backend = resolve(backend)
    with torch.inference_mode(False), torch.no_grad():
        return _build(model, example, backend)


def _build(model, example, backend: str) -> tuple[Network, str]:
    if backend == "onnx":
        try:
            return OnnxNetwork(model, example), "onnx"
        except Exception:  # noqa: BLE001 - any export failure: the trace below is always right
            backend = "jit"
    if backend == "jit":
        try:
            return trace(model, example), "jit"
        except Exception:  # noqa: BLE001 - any tracing failure: the eager module is always right
            pass
    return model.eval(), "eager"
