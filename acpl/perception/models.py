"""Foundation vision models through transformers: Grounding DINO, SAM, DINOv2.

Every model loads with ``from_pretrained`` from a hub name or a local folder
(a folder written by ``save_pretrained``, or a hub snapshot copied to a
machine without internet). :func:`save_tiny_models` writes tiny randomly
initialised versions of all three, with their processors, so the real loading
and inference code runs in tests and on offline machines; their outputs mean
nothing. The image processors used are the Pillow ones: torchvision from PyPI
does not import beside the CPU torch this project installs.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from acpl.errors import AcplError, InputError

#: The real checkpoints: model -> (environment variable that overrides it, default hub name).
SOURCES: dict[str, tuple[str, str]] = {
    "grounding-dino": ("ACPL_GROUNDING_DINO", "IDEA-Research/grounding-dino-tiny"),
    "sam": ("ACPL_SAM", "facebook/sam-vit-base"),
    "dinov2": ("ACPL_DINOV2", "facebook/dinov2-small"),
}


def model_source(model: str) -> str:
    """Where ``model``'s weights come from: its environment variable (read now) or its default."""
    if model not in SOURCES:
        raise InputError(f"unknown vision model {model!r}; choose from {', '.join(SOURCES)}")
    variable, default = SOURCES[model]
    return os.environ.get(variable, default)


class WeightsNotFound(AcplError, OSError):
    """A model's weights are neither on this machine nor reachable on the hub."""


def hub_reachable(host: str = "huggingface.co", timeout: float = 3.0) -> bool:
    """Whether the model hub answers at all (transformers retries for minutes when it does not)."""
    import socket

    try:
        socket.create_connection((host, 443), timeout=timeout).close()
        return True
    except OSError:
        return False


def load_pretrained(cls, source: str | Path, **kwargs):
    """``cls.from_pretrained(source)`` from a local folder or the local cache first, then the hub
    if it can be reached, with an error that says what to do when the weights are missing."""
    hint = ("Give a local folder with the weights (save_pretrained or a copied hub snapshot), or set "
            "ACPL_GROUNDING_DINO / ACPL_SAM / ACPL_DINOV2 to one.")
    try:
        return cls.from_pretrained(str(source), local_files_only=True, **kwargs)
    except OSError as local_error:
        if Path(str(source)).exists() or os.environ.get("HF_HUB_OFFLINE") == "1" or not hub_reachable():
            raise WeightsNotFound(f"could not load {cls.__name__} from {source!r}: not on this machine and the hub "
                          f"is out of reach ({local_error.__class__.__name__}). {hint}") from local_error
    try:
        return cls.from_pretrained(str(source), **kwargs)
    except OSError as e:
        raise WeightsNotFound(f"could not load {cls.__name__} from {source!r}: {e}\n{hint}") from e


def weights_available() -> bool:
    """Whether Grounding DINO, SAM and DINOv2 all load without the network (local folders or cache)."""
    from transformers import AutoConfig

    try:
        for model in SOURCES:
            AutoConfig.from_pretrained(model_source(model), local_files_only=True)
        return True
    except OSError:
        return False


class GroundedSam:
    """Text prompt + RGB -> Grounding DINO's best box -> SAM's best mask for that box."""

    name = "grounded-sam"

    def __init__(self, detector: str | Path | None = None, segmenter: str | Path | None = None,
                 box_threshold: float = 0.3, text_threshold: float = 0.25):
        """``detector``, ``segmenter``: hub names or local folders (default: :func:`model_source`)."""
        from transformers import AutoProcessor, GroundingDinoForObjectDetection, SamModel, SamProcessor

        detector = detector or model_source("grounding-dino")
        segmenter = segmenter or model_source("sam")

        self.det_processor = load_pretrained(AutoProcessor, detector)
        self.detector = load_pretrained(GroundingDinoForObjectDetection, detector).eval()
        self.sam_processor = load_pretrained(SamProcessor, segmenter)
        self.sam = load_pretrained(SamModel, segmenter).eval()
        self.box_threshold, self.text_threshold = box_threshold, text_threshold

    def box(self, rgb: np.ndarray, prompt: str) -> tuple[np.ndarray, float] | None:
        """Best box (x0, y0, x1, y1 in pixels) for ``prompt`` and its score; None if none passes."""
        import torch
        from PIL import Image

        image = Image.fromarray(rgb)
        text = prompt.lower().strip().rstrip(".") + "."  # Grounding DINO wants lower case, '.'-ended phrases
        inputs = self.det_processor(images=image, text=text, return_tensors="pt")
        with torch.no_grad():
            out = self.detector(**inputs)
        res = self.det_processor.post_process_grounded_object_detection(
            out, inputs["input_ids"], threshold=self.box_threshold, text_threshold=self.text_threshold,
            target_sizes=[rgb.shape[:2]])[0]
        if len(res["scores"]) == 0:
            return None
        i = int(res["scores"].argmax())
        return res["boxes"][i].numpy().astype(np.float64), float(res["scores"][i])

    def mask_in_box(self, rgb: np.ndarray, box: np.ndarray) -> np.ndarray:
        import torch
        from PIL import Image

        inputs = self.sam_processor(images=Image.fromarray(rgb), input_boxes=[[box.tolist()]], return_tensors="pt")
        with torch.no_grad():
            out = self.sam(**inputs)
        masks = self.sam_processor.image_processor.post_process_masks(
            out.pred_masks, inputs["original_sizes"], inputs["reshaped_input_sizes"])[0][0]
        return masks[int(out.iou_scores[0, 0].argmax())].numpy().astype(bool)

    def segment(self, image, prompt: str) -> np.ndarray | None:
        """Mask of ``prompt`` in an RGB image (or a :class:`~acpl.perception.vision.View`); None if not found."""
        rgb = image.rgb if hasattr(image, "rgb") else image
        found = self.box(rgb, prompt)
        return None if found is None else self.mask_in_box(rgb, found[0])


def save_tiny_models(folder: str | Path) -> dict[str, Path]:
    """Write tiny random Grounding DINO, SAM and DINOv2 models with processors under ``folder``."""
    from transformers import (BertConfig, BertTokenizer, Dinov2Config, Dinov2Model, GroundingDinoConfig,
                              GroundingDinoForObjectDetection, GroundingDinoImageProcessorPil,
                              GroundingDinoProcessor, SamConfig, SamImageProcessorPil, SamMaskDecoderConfig,
                              SamModel, SamProcessor, SamPromptEncoderConfig, SamVisionConfig, SwinConfig)

    root = Path(folder)
    paths = {k: root / k for k in ("grounding-dino", "sam", "dinov2")}
    for p in paths.values():
        p.mkdir(parents=True, exist_ok=True)
    # Grounding DINO hard-codes the ids of [CLS], [SEP], '.' and '?' (101, 102, 1012, 1029).
    vocab = [f"[unused{i}]" for i in range(1030)]
    for i, tok in {0: "[PAD]", 100: "[UNK]", 101: "[CLS]", 102: "[SEP]", 103: "[MASK]", 1012: ".", 1029: "?"}.items():
        vocab[i] = tok
    for i, word in enumerate(["a", "tea", "cup", "saucer", "teapot", "coaster", "sugar", "bowl", "teaspoon", "spoon"]):
        vocab[200 + i] = word
    vocab_file = paths["grounding-dino"] / "vocab.txt"
    vocab_file.write_text("\n".join(vocab) + "\n")
    swin = SwinConfig(embed_dim=8, depths=[1, 1, 1, 1], num_heads=[1, 1, 1, 1], window_size=4, image_size=64,
                      out_features=["stage2", "stage3", "stage4"])
    bert = BertConfig(vocab_size=1030, hidden_size=32, num_hidden_layers=1, num_attention_heads=2,
                      intermediate_size=32, max_position_embeddings=64)
    gd = GroundingDinoConfig(backbone_config=swin, text_config=bert, d_model=32, encoder_layers=1,
                             decoder_layers=2, encoder_ffn_dim=32, decoder_ffn_dim=32, encoder_attention_heads=2,
                             decoder_attention_heads=2, num_queries=10, encoder_n_points=2, decoder_n_points=2,
                             max_text_len=32, use_timm_backbone=False)
    GroundingDinoForObjectDetection(gd).save_pretrained(paths["grounding-dino"])
    GroundingDinoProcessor(
        image_processor=GroundingDinoImageProcessorPil(size={"shortest_edge": 64, "longest_edge": 96}),
        tokenizer=BertTokenizer(str(vocab_file)),
    ).save_pretrained(paths["grounding-dino"])
    sam = SamConfig(
        vision_config=SamVisionConfig(hidden_size=16, num_hidden_layers=1, num_attention_heads=2, mlp_dim=32,
                                      output_channels=16, image_size=64, patch_size=16, global_attn_indexes=[0], num_pos_feats=8,
                                      window_size=2),
        prompt_encoder_config=SamPromptEncoderConfig(hidden_size=16, image_size=64, patch_size=16, mask_input_channels=4),
        mask_decoder_config=SamMaskDecoderConfig(hidden_size=16, num_hidden_layers=2, num_attention_heads=2, mlp_dim=32,
                                                 iou_head_hidden_dim=16),
    )
    SamModel(sam).save_pretrained(paths["sam"])
    # SAM's processor must resize to the model's own image size
    SamProcessor(image_processor=SamImageProcessorPil(size={"longest_edge": 64}, pad_size={"height": 64, "width": 64})
                 ).save_pretrained(paths["sam"])
    Dinov2Model(Dinov2Config(hidden_size=16, num_hidden_layers=1, num_attention_heads=2, intermediate_size=32,
                             patch_size=14, image_size=224)).save_pretrained(paths["dinov2"])
    return paths
