"""CPU threads for torch: how many, chosen so that a shared machine does not collapse.

Measured on 2 cores (benchmarks/bench_policy.py, ``contended`` rows): with one other
busy process, torch's default of one thread per core makes a batch-1 action chunk
and a training step tens of times slower (its worker threads wait on each other),
while one thread is as fast at batch 1 as two on an idle machine. So:

* ``OMP_NUM_THREADS``, when set, is honoured everywhere;
* inference (evaluation, control) uses 1 thread;
* training uses half the cores (at least 1, at most 4);
* ``--threads N`` on the command line overrides both.
"""

from __future__ import annotations

import os

import torch

from acpl.errors import InputError

#: most threads training takes by default (a 1.1 M-parameter network at batch 64 gains little beyond)
MAX_TRAIN_THREADS = 4


def env_threads() -> int | None:
    """``OMP_NUM_THREADS`` as a positive int, or None when unset; a ValueError names a bad value."""
    raw = os.environ.get("OMP_NUM_THREADS", "").strip()
    if not raw:
        return None
    try:
        n = int(raw)
    except ValueError:
        n = 0
    if n < 1:
        raise InputError(f"OMP_NUM_THREADS={raw!r} is not a positive whole number of threads")
    return n


def inference_threads() -> int:
    """Threads for batch-1 prediction: ``OMP_NUM_THREADS`` or 1."""
    return env_threads() or 1


def train_threads() -> int:
    """Threads for training: ``OMP_NUM_THREADS`` or half the cores, between 1 and 4."""
    return env_threads() or max(1, min(MAX_TRAIN_THREADS, (os.cpu_count() or 2) // 2))


def use_threads(n: int) -> int:
    """Set torch's intra-op threads to ``n`` (>= 1) and return it."""
    if int(n) < 1:
        raise InputError(f"threads must be at least 1, got {n}")
    torch.set_num_threads(int(n))
    return int(n)


def die_with_parent() -> None:
    """Pool initializer: end this worker when the process that started it ends (Linux;
    elsewhere a no-op). A killed study otherwise leaves workers that go on training and
    writing results under a folder the next run is using."""
    import signal
    import sys

    if not sys.platform.startswith("linux"):
        return
    try:
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    except OSError:  # no libc of that name: keep the default
        pass
