"""Local image features at given pixels, behind one interface.

The vision pipeline finds an object's affordance region by matching features
of stored reference points against the pixels of the object seen now.
Two extractors share the interface ``describe(rgb, pixels) -> (N, D)`` with
unit-length rows: :class:`Dinov2Features` (DINOv2 patch tokens via
transformers, the paper's choice: semantic, so it carries over to other
instances of a category) and :class:`SiftFeatures` (OpenCV's SIFT at a fixed
scale: needs no weights, for tests and offline machines). Pixels are (u, v):
column, row.
"""

from __future__ import annotations

from typing import Protocol

import cv2
import numpy as np


class Features(Protocol):
    name: str

    def describe(self, rgb: np.ndarray, pixels: np.ndarray) -> np.ndarray:
        """(N, D) unit descriptors of the (N, 2) pixels (u, v) of an (H, W, 3) uint8 image."""


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=1, keepdims=True), 1e-12)


class SiftFeatures:
    """SIFT descriptors computed at the given pixels (no detection), at one scale."""

    name = "sift"

    def __init__(self, size: float = 24.0):
        self.size = size
        self._sift = cv2.SIFT_create()

    def describe(self, rgb: np.ndarray, pixels: np.ndarray) -> np.ndarray:
        gray = cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2GRAY)
        kps = [cv2.KeyPoint(float(u), float(v), self.size, -1, 0, 0, i) for i, (u, v) in enumerate(pixels)]
        kps, desc = self._sift.compute(gray, kps)
        out = np.zeros((len(pixels), 128), np.float32)
        if desc is not None:  # SIFT may drop points at the border; keep rows aligned by class_id
            out[[k.class_id for k in kps]] = desc
        return _unit(out)


IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], np.float32)


class Dinov2Features:
    """DINOv2 patch tokens of a crop around the pixels, sampled bilinearly at them.

    ``source``: a transformers model name or a local folder (default: ``ACPL_DINOV2``,
    else ``facebook/dinov2-small``); a :class:`transformers.Dinov2Model` may be passed
    as ``model`` instead.
    """

    name = "dinov2"

    def __init__(self, source: str | None = None, model=None, crop: int = 224, margin: int = 16):
        if model is None:
            from acpl.perception.models import load_pretrained, model_source
            from transformers import Dinov2Model

            model = load_pretrained(Dinov2Model, source or model_source("dinov2"))
        self.model = model.eval()
        self.patch = int(model.config.patch_size)
        self.crop = crop - crop % self.patch
        self.margin = margin

    def describe(self, rgb: np.ndarray, pixels: np.ndarray) -> np.ndarray:
        import torch
        import torch.nn.functional as F

        pixels = np.asarray(pixels, np.float64)
        h, w = rgb.shape[:2]
        u0, v0 = np.maximum(pixels.min(axis=0) - self.margin, 0).astype(int)
        u1, v1 = np.minimum(pixels.max(axis=0) + self.margin + 1, [w, h]).astype(int)
        side = max(u1 - u0, v1 - v0)  # a square crop keeps the aspect ratio
        u1, v1 = min(u0 + side, w), min(v0 + side, h)
        crop = (rgb[v0:v1, u0:u1].astype(np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
        x = torch.from_numpy(np.ascontiguousarray(crop.transpose(2, 0, 1)))[None]
        x = F.interpolate(x, size=(self.crop, self.crop), mode="bilinear", align_corners=False)
        with torch.no_grad():
            tokens = self.model(pixel_values=x).last_hidden_state[:, 1:]  # drop the class token
        g = self.crop // self.patch
        fmap = tokens.reshape(1, g, g, -1).permute(0, 3, 1, 2)
        # grid_sample wants [-1, 1] over the crop's extent
        gu = (pixels[:, 0] - u0 + 0.5) / (u1 - u0) * 2 - 1
        gv = (pixels[:, 1] - v0 + 0.5) / (v1 - v0) * 2 - 1
        grid = torch.tensor(np.stack([gu, gv], axis=1), dtype=torch.float32)[None, :, None]
        desc = F.grid_sample(fmap, grid, mode="bilinear", align_corners=False)[0, :, :, 0].T
        return _unit(desc.numpy().astype(np.float32))
