#!/usr/bin/env python3
"""Where a model's novel-view PSNR goes: an error budget by oracles.

Each reconstruction of an `art benchmark` output (OUT/recon/SAMPLE) is
scored again by `art eval` with one thing replaced by the truth at a time,
so that the gain of each replacement measures what that part of the
prediction costs:

  predicted                         the reconstruction as it is
  true colours                      every part's texture replaced by the
                                    true part's mean colour (flat)
  true boxes                        every predicted mesh carried from its
                                    predicted box into the true one (per
                                    axis: x' = c* + (x - c) * s*/s)
  true boxes + joints               ... and the true motion types, axes,
                                    pivots and state values
  cuboids, predicted boxes          every part drawn as its predicted box
                                    (flat true colour)
  cuboids, true boxes + joints      every part drawn as its true box
  true shapes, true colours         the true meshes, flat true colours
  true shapes, grey                 the true meshes, flat grey

The true part colour is the alpha-weighted mean of the sample's per-part
images (parts/). Usage:

  scripts/error-budget.py --bench OUT --data DATA [--art target/release/art]
      [--work DIR] [--limit N] [--json FILE]

DATA holds the samples that OUT scored (gt/, novel/, parts/). Prints a
markdown table (mean mesh PSNR and Chamfer distance per variant).
"""
import argparse
import glob
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

import numpy as np
from PIL import Image

GREY = (0.42, 0.42, 0.41)


def true_colours(sample, parts):
    """Alpha-weighted mean colour of each part over its per-part images."""
    out = []
    for k in range(parts):
        acc, weight = np.zeros(3), 0.0
        for path in glob.glob(f"{sample}/parts/s*_v*_p{k}.png"):
            im = np.asarray(Image.open(path).convert("RGBA")).astype(float) / 255
            alpha = im[..., 3:]
            acc += (im[..., :3] * alpha).sum((0, 1))
            weight += alpha.sum()
        out.append(tuple(acc / weight) if weight > 0 else GREY)
    return out


def flat_textures(folder, colours):
    for k, colour in enumerate(colours):
        tex = f"{folder}/meshes/part_{k}.png"
        size = Image.open(tex).size if os.path.exists(tex) else (4, 4)
        Image.new("RGB", size, tuple(int(round(c * 255)) for c in colour)).save(tex)


def remap_mesh(path, centre, size, centre_true, size_true):
    c, s = np.array(centre), np.maximum(np.array(size), 1e-9)
    ct, st = np.array(centre_true), np.array(size_true)
    lines = []
    for line in open(path):
        if line.startswith("v "):
            x = np.array([float(v) for v in line.split()[1:4]])
            x = ct + (x - c) * st / s
            line = "v %.7f %.7f %.7f\n" % tuple(x)
        lines.append(line)
    open(path, "w").writelines(lines)


def cuboid_mesh(path, centre, size):
    c, h = np.array(centre), np.array(size) / 2
    corners = [c + h * np.array([x, y, z]) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    name = os.path.basename(path)[:-4]
    lines = [f"mtllib {name}.mtl", "o box"] + ["v %.7f %.7f %.7f" % tuple(p) for p in corners]
    lines.append("vt 0.5 0.5")
    for a, b, cc, d in quads:
        lines += [f"f {a + 1}/1 {b + 1}/1 {cc + 1}/1", f"f {a + 1}/1 {cc + 1}/1 {d + 1}/1"]
    open(path, "w").write("\n".join(lines) + "\n")


JOINT_KEYS = ["motion", "axis", "pivot", "values", "limits"]


def variant(name, rec, sample, work):
    """Writes the variant `name` of reconstruction `rec` into `work`."""
    gt = json.load(open(f"{sample}/gt/parts.json"))
    if name.startswith("true shapes"):
        shutil.copytree(f"{sample}/gt", work)
        parts = len(gt["parts"])
        colours = true_colours(sample, parts) if name.endswith("true colours") else [GREY] * parts
        flat_textures(work, colours)
        return
    shutil.copytree(rec, work)
    pj = json.load(open(f"{work}/parts.json"))
    parts = len(pj["parts"])
    truth = gt["parts"][:parts]
    colours = true_colours(sample, parts)
    for k, part in enumerate(pj["parts"]):
        mesh = f"{work}/{part['mesh']}"
        box, box_true = part["bbox"], truth[k]["bbox"]
        if name == "true colours":
            continue
        if name.startswith("true boxes"):
            if os.path.exists(mesh):
                remap_mesh(mesh, box["center"], box["size"], box_true["center"], box_true["size"])
            part["bbox"] = box_true
        if name.startswith("cuboids"):
            if "true" in name:
                part["bbox"] = box_true
            cuboid_mesh(mesh, part["bbox"]["center"], part["bbox"]["size"])
        if name.endswith("joints"):
            for key in JOINT_KEYS:
                part[key] = truth[k][key]
    if name == "true colours" or name.startswith("cuboids"):
        flat_textures(work, colours)
    json.dump(pj, open(f"{work}/parts.json", "w"))


VARIANTS = [
    "predicted",
    "true colours",
    "true boxes",
    "true boxes + joints",
    "cuboids, predicted boxes",
    "cuboids, true boxes + joints",
    "true shapes, true colours",
    "true shapes, grey",
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--bench", required=True, help="an `art benchmark` output folder")
    ap.add_argument("--data", required=True, help="the samples it scored")
    ap.add_argument("--art", default="target/release/art")
    ap.add_argument("--work", help="keep the variants here (default: a temporary folder)")
    ap.add_argument("--limit", type=int, default=0)
    ap.add_argument("--json", help="write the per-sample scores here")
    args = ap.parse_args()
    work = args.work or tempfile.mkdtemp(prefix="error-budget-")
    samples = sorted(os.listdir(f"{args.bench}/recon"))
    if args.limit:
        samples = samples[: args.limit]
    scores = {v: [] for v in VARIANTS}
    for s in samples:
        rec, sample = f"{args.bench}/recon/{s}", f"{args.data}/{s}"
        for v in VARIANTS:
            folder = f"{work}/{s}/{v.replace(' ', '_').replace(',', '').replace('+', 'and')}"
            shutil.rmtree(folder, ignore_errors=True)
            os.makedirs(os.path.dirname(folder), exist_ok=True)
            if v == "predicted":
                shutil.copytree(rec, folder)
            else:
                variant(v, rec, sample, folder)
            out = folder + ".json"
            run = subprocess.run([args.art, "eval", folder, sample, "--json", out, "--force"],
                                 capture_output=True, text=True)
            if run.returncode != 0:
                sys.exit(f"art eval {folder} {sample}: {run.stderr.strip()}")
            m = json.load(open(out))
            scores[v].append({"sample": s, "psnr": m["psnr"], "chamfer": m["chamfer"]})
        print(s, " ".join(f"{scores[v][-1]['psnr']:.2f}" for v in VARIANTS), file=sys.stderr)
    print(f"| variant ({len(samples)} samples) | mesh PSNR | Chamfer |")
    print("|---|---|---|")
    for v in VARIANTS:
        psnr = statistics.mean(x["psnr"] for x in scores[v])
        chamfer = statistics.mean(x["chamfer"] for x in scores[v])
        print(f"| {v} | {psnr:.2f} | {chamfer:.4f} |")
    if args.json:
        json.dump(scores, open(args.json, "w"), indent=1)
    if not args.work:
        shutil.rmtree(work)


if __name__ == "__main__":
    main()
