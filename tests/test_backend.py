"""Where a policy's network runs (acpl.backend): the choices, their fall-backs and their outputs."""

import pytest
import torch

from acpl import backend as B
from acpl.errors import InputError
from acpl.unet import ConditionalUnet1D


def _tiny():
    torch.manual_seed(0)
    model = ConditionalUnet1D(11, 12, (8, 16), 8, 5, 4).eval()
    example = (torch.zeros(1, 16, 11), torch.zeros(1), torch.zeros(1, 12))
    return model, example


def test_auto_follows_the_environment_variable_else_onnx_where_installed(monkeypatch):
    monkeypatch.delenv(B.ENV, raising=False)
    monkeypatch.setattr(B, "onnx_available", lambda: True)
    assert B.resolve("auto") == "onnx"  # the default since session 29 (docs/sampling)
    monkeypatch.setattr(B, "onnx_available", lambda: False)
    assert B.resolve("auto") == "jit"  # without the extra: the trace, never an error
    monkeypatch.setattr(B, "onnx_available", lambda: True)
    monkeypatch.setenv(B.ENV, "eager")
    assert B.resolve("auto") == "eager"
    assert B.resolve("jit") == "jit"  # a backend named by the caller wins over the variable
    monkeypatch.setenv(B.ENV, "onnx")
    assert B.resolve("auto") == "onnx"
    monkeypatch.setenv(B.ENV, "auto")
    assert B.resolve("auto") == "onnx"
    monkeypatch.setenv(B.ENV, "gpu")
    with pytest.raises(InputError, match="ACPL_BACKEND='gpu' is not one of auto, onnx, jit, eager"):
        B.resolve("auto")


def test_onnx_without_its_extra_is_an_error_that_names_the_extra(monkeypatch):
    monkeypatch.setattr(B, "onnx_available", lambda: False)
    with pytest.raises(InputError, match=r"pip install 'acpl\[onnx\]'"):
        B.resolve("onnx")


def test_an_export_that_fails_falls_back_to_the_trace(monkeypatch):
    model, example = _tiny()
    monkeypatch.setattr(B, "onnx_available", lambda: True)

    def broken(*args, **kwargs):
        raise RuntimeError("no exporter here")

    monkeypatch.setattr(B, "OnnxNetwork", broken)
    net, built = B.build(model, example, "onnx")
    assert built == "jit" and isinstance(net, torch.jit.ScriptModule)
    monkeypatch.setattr(B, "trace", broken)
    net, built = B.build(model, example, "onnx")
    assert built == "eager" and net is model


def test_the_exported_network_computes_the_module_and_checks_its_shapes():
    assert B.onnx_available(), "the onnx extra is part of the dev install (scripts/setup.sh)"
    model, example = _tiny()
    net, built = B.build(model, example, "onnx")
    assert built == "onnx"
    x, t, cond = torch.randn(1, 16, 11), torch.tensor([17.0]), torch.randn(1, 12)
    with torch.no_grad():
        torch.testing.assert_close(net(x, t, cond), model(x, t, cond), atol=1e-5, rtol=1e-4)
    with pytest.raises(InputError, match=r"takes x of shape \(1, 16, 11\), got \(2, 16, 11\)"):
        net(torch.randn(2, 16, 11), torch.zeros(2), torch.randn(2, 12))


def test_weights_version_grows_with_an_in_place_change():
    model, _ = _tiny()
    before = B.weights_version(model)
    with torch.no_grad():
        next(model.parameters()).add_(1.0)
    assert B.weights_version(model) > before
