"""The benchmark scripts run on today's policies (they time; these tests check they still work, not speed)."""

import importlib.util
import os
import sys

import pytest

BENCH = os.path.join(os.path.dirname(__file__), "..", "benchmarks")


def _module(name: str):
    sys.path.insert(0, BENCH)  # the scripts import their _results helper from beside them
    try:
        spec = importlib.util.spec_from_file_location(name, os.path.join(BENCH, f"{name}.py"))
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(BENCH)


def test_the_policy_benchmark_builds_its_table_from_default_policies(monkeypatch):
    """It broke once unnoticed: the default's declared held site left its policies without a state size."""
    bench = _module("bench_policy")
    monkeypatch.setattr(bench, "NETWORKS", (("authors", (8, 16), 8), ("acpl", (8, 16), 8)))
    monkeypatch.setattr(bench, "SAMPLERS", (("ddim-2", "ddim", 2), ("flow-1", "flow", 1)))
    rows = bench.networks_table(repeats=1)
    assert [r["network"] for r in rows] == ["authors", "acpl"]
    for r in rows:
        assert r["forward_onnx_ms"] > 0 and r["forward_traced_ms"] > 0
        assert set(r["chunk_ms"]) == {"ddpm-50 eager", "ddim-2", "flow-1", "ddim-2 onnx", "flow-1 onnx"}
        assert r["speedup_vs_authors"].keys() == r["chunk_ms"].keys()
    threads = bench.threads_table(repeats=1, contended=False)
    assert [(r["threads"], r["backend"]) for r in threads] == [(1, "jit"), (1, "onnx"), (2, "jit"), (2, "onnx")]
    assert all(r["flow-2_chunk_ms"] > 0 and r["train_step_ms"] > 0 for r in threads)
    text = bench.markdown({"networks": rows, "threads": threads, "meta": {"machine": "m", "cpus": 2, "torch": "t",
                                                                          "repeats": 1}})
    assert "ONNX Runtime" in text and "| authors |" in text and "| 0 | 2 | onnx |" in text


@pytest.mark.parametrize("arg, parsed", [
    ("ck", ("ck", None, None, "auto")),
    ("ck:ddpm", ("ck", "ddpm", None, "auto")),
    ("ck:flow-4:onnx", ("ck", "flow", 4, "onnx")),
    ("ck:ddim-10:eager", ("ck", "ddim", 10, "eager")),
    ("ck:jit", ("ck", None, None, "jit")),
])
def test_the_episode_benchmark_reads_sampler_and_backend(arg, parsed):
    assert _module("bench_episode").parse_variant(arg) == parsed
