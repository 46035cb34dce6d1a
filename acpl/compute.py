"""CPU threads for torch: how many, chosen so that a shared machine does not collapse.

Measured on 2 cores (benchmarks/bench_policy.py, ``contended`` rows): with one other
busy process, torch's default of one thread per core makes a batch-1 action chunk
and a training step tens of times slower (its worker threads wait on each other),
while one thread is as fast at batch 1 as two on an idle machine. So:

* ``OMP_NUM_THREADS``, when set, is honoured everywhere;
* inference (evaluation, control) uses 1 thread;
* training uses half the cores (at least 1, at most 4);
* ``--threads N`` on the command line overrides both;
* work made of independent single-threaded jobs (``acpl reproduce``'s cells) runs one
  job per usable core (:func:`usable_cores`) unless ``--jobs`` says otherwise.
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


def usable_cores() -> int:
    """The CPU cores this process may run on: its affinity mask where the OS keeps one (a container
    limited to 2 of 64 cores reports 2), else ``os.cpu_count()``; at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # macOS and Windows keep no affinity mask
        return max(1, os.cpu_count() or 1)


def inference_threads() -> int:
    """Threads for batch-1 prediction: ``OMP_NUM_THREADS`` or 1."""
    return env_threads() or 1


def train_threads() -> int:
    """Threads for training: ``OMP_NUM_THREADS`` or half the cores, between 1 and 4."""
    return env_threads() or max(1, min(MAX_TRAIN_THREADS, usable_cores() // 2))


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


#: ``ray`` argument of :func:`run_parallel` that starts a Ray on this machine.
RAY_LOCAL = "local"


def machine() -> dict:
    """What a number was measured on: CPU model, cores, torch and Python versions. Training is
    bit-reproducible on one machine at one thread, but not across CPU models (session 22: the
    same code, data and seed gave final losses 1e-9 to 2% apart), so results record it."""
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f if line.startswith("model name")), cpu)
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "torch": torch.__version__, "python": platform.python_version()}


def run_parallel(fn, jobs: list, n_jobs: int, ray: str | None = None):
    """``fn(job)`` for every job, yielded as each finishes (in any order).

    ``ray`` None: ``n_jobs`` local processes side by side (in this process when 1).
    ``ray="local"``: as Ray tasks on a Ray started here with ``n_jobs`` CPUs; any
    other string is the address of a running Ray cluster (``"auto"``,
    ``"ray://HOST:10001"``), whose CPUs set the pace. Every job takes one CPU and
    writes its own outputs, so on a cluster the output folder must be on storage
    every node sees, and acpl must be installed on the nodes. Ray is imported only here.
    """
    if not jobs:
        return
    if ray is not None:
        yield from _run_ray(fn, jobs, n_jobs, ray)
        return
    if n_jobs <= 1 or len(jobs) == 1:
        yield from map(fn, jobs)
        return
    import multiprocessing as mp

    pool = mp.get_context("spawn").Pool(min(n_jobs, len(jobs)), initializer=die_with_parent)
    try:
        yield from pool.imap_unordered(fn, jobs)
    finally:
        pool.close()
        pool.join()


def _run_ray(fn, jobs: list, n_jobs: int, address: str):
    try:
        import ray
    except ImportError as e:
        raise InputError("--ray needs Ray, an optional extra: pip install 'acpl[ray]'") from e
    env = {k: os.environ[k] for k in ("MUJOCO_GL", "OMP_NUM_THREADS") if k in os.environ}
    started = not ray.is_initialized()
    if started:
        local = address == RAY_LOCAL
        ray.init(address=None if local else address, num_cpus=max(1, n_jobs) if local else None,
                 include_dashboard=False, runtime_env={"env_vars": env}, log_to_driver=False,
                 configure_logging=False)
    task = ray.remote(num_cpus=1, max_retries=0)(fn)
    pending = [task.remote(job) for job in jobs]
    try:
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            yield ray.get(done[0])
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()
