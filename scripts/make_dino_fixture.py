#!/usr/bin/env python3
"""Make the DINOv2 test fixture of the `art-model` crate (`art_model::dino`).

A tiny Hugging Face `transformers.Dinov2Model` (hidden 32, 2 layers, 2 heads,
MLP ratio 4, 56x56 images, 14x14 patches: a 4x4 patch grid) with a fixed
torch seed and random weights -- every parameter, biases, layer norms and
layer scales included, is drawn at random so that each one matters -- is run
on fixed random inputs, and written to crates/art-model/tests/fixtures/:

    dino_tiny.safetensors       the weights, under the official names of the
                                Hugging Face checkpoints (e.g. the files of
                                facebook/dinov2-small):
                                  embeddings.{cls_token,mask_token,position_embeddings}
                                  embeddings.patch_embeddings.projection.{weight,bias}
                                  encoder.layer.{i}.norm1.{weight,bias}
                                  encoder.layer.{i}.attention.attention.{query,key,value}.{weight,bias}
                                  encoder.layer.{i}.attention.output.dense.{weight,bias}
                                  encoder.layer.{i}.layer_scale1.lambda1
                                  encoder.layer.{i}.norm2.{weight,bias}
                                  encoder.layer.{i}.mlp.fc1.{weight,bias}
                                  encoder.layer.{i}.mlp.fc2.{weight,bias}
                                  encoder.layer.{i}.layer_scale2.lambda1
                                  layernorm.{weight,bias}
                                transformers >= 5 names the attention modules
                                `attention.{q,k,v,o}_proj` in memory and
                                renames the checkpoint names on load (its
                                conversion_mapping.py); this script maps the
                                in-memory names back, and checks that
                                `Dinov2Model.from_pretrained` loads the file
                                with no missing or unexpected key and gives
                                the same output.
    dino_tiny_config.json       the model's config (HF config.json format)
    dino_tiny_io.safetensors    inputs and Hugging Face's outputs:
        pixel_values               [2, 3, 56, 56]  (already "normalised")
        last_hidden_state          [2, 17, 32]     Dinov2Model(pixel_values)
        pixel_values_interp        [1, 3, 70, 42]  a 5x3 patch grid
        last_hidden_state_interp   [1, 16, 32]     (bicubic position
                                                   interpolation, as HF does)
        patch_features_p3          [2, 9, 32]      last_hidden_state[:, 1:] as a
        patch_features_p6          [2, 36, 32]     4x4 map, bilinearly resampled
                                                   (F.interpolate, align_corners
                                                   False) to 3x3 / 6x6, row-major
        raw_image                  [1, 3, 61, 47]  an image of arbitrary size
        raw_image_resized          [1, 3, 56, 42]  F.interpolate bilinear
                                                   (align_corners False) to the
                                                   nearest multiples of 14
    README.md                   the versions used

Requirements (installed by hand, this script installs nothing), e.g.:

    python3 -m venv /tmp/dino-venv
    /tmp/dino-venv/bin/pip install torch transformers safetensors
    /tmp/dino-venv/bin/python scripts/make_dino_fixture.py

usage: make_dino_fixture.py [--out DIR]
"""

import argparse
import json
import platform
import sys
import tempfile
from pathlib import Path

import torch
import torch.nn.functional as F
import transformers
from safetensors.torch import save_file
from transformers import Dinov2Config, Dinov2Model

SEED = 20240614

# transformers >= 5 in-memory name -> official checkpoint name (the inverse of
# the "Dinov2Model" renamings in transformers/conversion_mapping.py).
TO_CHECKPOINT = [
    ("attention.q_proj.", "attention.attention.query."),
    ("attention.k_proj.", "attention.attention.key."),
    ("attention.v_proj.", "attention.attention.value."),
    ("attention.o_proj.", "attention.output.dense."),
]


def checkpoint_name(name: str) -> str:
    for new, old in TO_CHECKPOINT:
        name = name.replace(new, old)
    return name


def randomise(model: torch.nn.Module, gen: torch.Generator) -> None:
    """Every parameter random: weights ~ N(0, 1/fan_in), biases ~ N(0, 0.1),
    norm weights and layer scales ~ 1 + N(0, 0.2), embeddings ~ N(0, 0.5)."""
    with torch.no_grad():
        for name, p in model.named_parameters():
            noise = torch.randn(p.shape, generator=gen)
            if name.endswith("lambda1") or ("norm" in name and name.endswith("weight")):
                p.copy_(1.0 + 0.2 * noise)
            elif name.endswith("bias"):
                p.copy_(0.1 * noise)
            elif name.startswith("embeddings.") and "patch_embeddings" not in name:
                p.copy_(0.5 * noise)
            else:
                fan_in = p[0].numel()
                p.copy_(noise / fan_in**0.5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    root = Path(__file__).resolve().parent.parent
    ap.add_argument("--out", type=Path, default=root / "crates/art-model/tests/fixtures")
    args = ap.parse_args()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)

    torch.manual_seed(SEED)
    gen = torch.Generator().manual_seed(SEED)
    cfg = Dinov2Config(
        hidden_size=32,
        num_hidden_layers=2,
        num_attention_heads=2,
        mlp_ratio=4,
        image_size=56,
        patch_size=14,
        num_channels=3,
        layer_norm_eps=1e-6,
        layerscale_value=1.0,
        qkv_bias=True,
        use_swiglu_ffn=False,
        hidden_act="gelu",
    )
    model = Dinov2Model(cfg).eval()
    randomise(model, gen)

    state = {checkpoint_name(k): v.detach().contiguous().clone() for k, v in model.state_dict().items()}

    pixel_values = torch.randn((2, 3, 56, 56), generator=gen)
    pixel_values_interp = torch.randn((1, 3, 70, 42), generator=gen)
    raw_image = torch.rand((1, 3, 61, 47), generator=gen)
    with torch.no_grad():
        lhs = model(pixel_values=pixel_values).last_hidden_state
        lhs_interp = model(pixel_values=pixel_values_interp).last_hidden_state
        grid = lhs[:, 1:].reshape(2, 4, 4, 32).permute(0, 3, 1, 2)

        def resample(p: int) -> torch.Tensor:
            r = F.interpolate(grid, size=(p, p), mode="bilinear", align_corners=False)
            return r.flatten(2).transpose(1, 2).contiguous()

        feats3, feats6 = resample(3), resample(6)
        resized = F.interpolate(raw_image, size=(56, 42), mode="bilinear", align_corners=False)

        # The official names are what transformers loads: check it.
        with tempfile.TemporaryDirectory() as tmp:
            save_file(state, str(Path(tmp) / "model.safetensors"), metadata={"format": "pt"})
            cfg.save_pretrained(tmp)
            again, info = Dinov2Model.from_pretrained(tmp, output_loading_info=True)
            bad = {k: v for k, v in info.items() if v}
            if bad:
                print(f"from_pretrained of the official names reported {bad}", file=sys.stderr)
                return 1
            diff = (again.eval()(pixel_values=pixel_values).last_hidden_state - lhs).abs().max().item()
            if diff != 0.0:
                print(f"reloaded model differs by {diff}", file=sys.stderr)
                return 1

    save_file(state, str(out / "dino_tiny.safetensors"), metadata={"format": "pt"})
    (out / "dino_tiny_config.json").write_text(cfg.to_json_string(use_diff=False))
    io = {
        "pixel_values": pixel_values,
        "last_hidden_state": lhs,
        "pixel_values_interp": pixel_values_interp,
        "last_hidden_state_interp": lhs_interp,
        "patch_features_p3": feats3,
        "patch_features_p6": feats6,
        "raw_image": raw_image,
        "raw_image_resized": resized,
    }
    save_file({k: v.contiguous() for k, v in io.items()}, str(out / "dino_tiny_io.safetensors"))

    versions = {
        "python": platform.python_version(),
        "torch": torch.__version__,
        "transformers": transformers.__version__,
        "safetensors": __import__("safetensors").__version__,
    }
    readme = f"""# DINOv2 test fixture

Made by `scripts/make_dino_fixture.py` (see its docstring for what each file
and tensor is) with random weights (seed {SEED}); no pretrained weights are
involved. Regenerate with:

    python3 -m venv /tmp/dino-venv
    /tmp/dino-venv/bin/pip install torch transformers safetensors
    /tmp/dino-venv/bin/python scripts/make_dino_fixture.py

Versions used for the committed files:

{chr(10).join(f"- {k} {v}" for k, v in versions.items())}

- `dino_tiny.safetensors`: `Dinov2Model(Dinov2Config(hidden_size=32,
  num_hidden_layers=2, num_attention_heads=2, mlp_ratio=4, image_size=56,
  patch_size=14))` weights under the official checkpoint names (checked to
  load into `Dinov2Model.from_pretrained` with no missing/unexpected key).
- `dino_tiny_config.json`: its config.json.
- `dino_tiny_io.safetensors`: inputs and Hugging Face's outputs
  (`last_hidden_state`, also at a 70x42 input that needs the bicubic
  position interpolation), bilinear patch-feature resampling to 3x3 / 6x6 and
  a bilinear resize of a 61x47 image to 56x42, all by torch.
"""
    (out / "README.md").write_text(readme)
    for f in sorted(out.iterdir()):
        print(f"{f.name}: {f.stat().st_size} bytes")
    print(json.dumps(versions))
    return 0


if __name__ == "__main__":
    sys.exit(main())
