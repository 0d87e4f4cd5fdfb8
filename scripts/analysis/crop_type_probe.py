#!/usr/bin/env python3
"""A diagnostic of the motion-type misses (docs/training.md, session 12): can
a small CNN tell a part's motion type from the pixels of its box alone?

Each movable part's rest box, grown by a margin, is projected into every
input view; the square around its image rectangle is resampled to 20×20 and
the 8 crops (4 views × 2 states) go through a shared CNN, pooled over the
views, into one revolute-vs-prismatic logit. Trained on true boxes (with a
little jitter) of the training split, it is then scored on true boxes, on
true boxes moved by noise, and on the boxes the model predicted (from an
`art benchmark --keep-recon` folder), with the labels of the parts the metric's Hungarian
matching on box centres pairs them with.

Not part of the tool (needs numpy, scipy, pillow and torch from PyPI):

  scripts/analysis/crop_type_probe.py crops runs/data-train train.npz --jitter 0.04 --size-jitter 0.15
  scripts/analysis/crop_type_probe.py crops runs/data-val-large vl-true.npz
  scripts/analysis/crop_type_probe.py crops runs/data-val-large vl-noisy.npz --jitter 0.08
  scripts/analysis/crop_type_probe.py crops runs/data-val-large vl-pred.npz --bench BENCH
  scripts/analysis/crop_type_probe.py train train.npz vl-true.npz vl-noisy.npz vl-pred.npz
"""
import argparse
import json
import os

import numpy as np
from PIL import Image
from scipy.optimize import linear_sum_assignment

CROP = 20  # crop side, pixels
MARGIN = 0.12  # added to each half-extent of the rest box (object radius 1)


def project_rect(world_from_camera, k, points_in_world):
    """The image rectangle (u0, u1, v0, v1) of points, NeRF camera convention."""
    fx, fy, cx, cy = k
    r, t = world_from_camera[:3, :3], world_from_camera[:3, 3]
    p_cam = (points_in_world - t) @ r
    z = np.maximum(-p_cam[:, 2], 1e-3)
    u = cx + fx * p_cam[:, 0] / z
    v = cy - fy * p_cam[:, 1] / z
    return u.min(), u.max(), v.min(), v.max()


def crop(image, rect):
    """The square around `rect`, bilinearly resampled to CROP² (white outside)."""
    u0, u1, v0, v1 = rect
    cu, cv = 0.5 * (u0 + u1), 0.5 * (v0 + v1)
    half = 0.5 * max(u1 - u0, v1 - v0, 4.0)
    g = (np.arange(CROP) + 0.5) / CROP * 2 - 1
    uu = np.broadcast_to(cu + half * g[None, :] - 0.5, (CROP, CROP))
    vv = np.broadcast_to(cv + half * g[:, None] - 0.5, (CROP, CROP))
    x0, y0 = np.floor(uu).astype(int), np.floor(vv).astype(int)
    ax, ay = (uu - x0)[..., None], (vv - y0)[..., None]
    h, w = image.shape[:2]

    def at(y, x):
        inside = (x >= 0) & (x < w) & (y >= 0) & (y < h)
        out = np.ones((CROP, CROP, 3), np.float32)
        out[inside] = image[y[inside], x[inside]]
        return out

    top = at(y0, x0) * (1 - ax) + at(y0, x0 + 1) * ax
    bottom = at(y0 + 1, x0) * (1 - ax) + at(y0 + 1, x0 + 1) * ax
    return ((1 - ay) * top + ay * bottom).transpose(2, 0, 1)


def box_corners(center, size):
    h = 0.5 * np.asarray(size) + MARGIN
    signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)])
    return np.asarray(center) + signs * h


def pairs_of(sample, truth, bench):
    """(box source part, true part) for every true movable part: the part
    itself, or with `bench` the predicted part the metric pairs it with."""
    if bench is None:
        return [(p, p) for p in truth["parts"]]
    pred = json.load(open(f"{bench}/recon/{sample}/parts.json"))["parts"]
    centre = lambda p: np.array(p["bbox"]["center"])
    cost = [[np.linalg.norm(centre(a) - centre(b)) for b in truth["parts"]] for a in pred]
    rows, cols = linear_sum_assignment(np.array(cost))
    return [(pred[i], truth["parts"][j]) for i, j in zip(rows, cols)]


def crops_command(a):
    rng = np.random.default_rng(a.seed)
    xs, ys, cats = [], [], []
    for sample in sorted(os.listdir(a.data)):
        d = f"{a.data}/{sample}"
        if not os.path.isfile(f"{d}/gt/parts.json"):
            continue
        truth = json.load(open(f"{d}/gt/parts.json"))
        t = json.load(open(f"{d}/transforms.json"))
        k = (t["fl_x"], t["fl_y"], t["cx"], t["cy"])
        frames = sorted(t["frames"], key=lambda f: f["state"])
        images = [np.asarray(Image.open(f"{d}/{f['file_path']}").convert("RGB"), np.float32) / 255 for f in frames]
        for source, part in pairs_of(sample, truth, a.bench):
            if part["motion"] == "static":
                continue
            center = np.array(source["bbox"]["center"]) + rng.normal(0, a.jitter, 3)
            size = np.array(source["bbox"]["size"]) * np.exp(rng.normal(0, a.size_jitter, 3))
            corners = box_corners(center, size)
            views = [crop(im, project_rect(np.array(f["transform_matrix"]), k, corners)) for im, f in zip(images, frames)]
            xs.append(np.stack(views))
            ys.append(int(part["motion"] == "revolute"))
            cats.append(truth["category"])
    np.savez_compressed(a.out, x=np.array(xs, np.float16), y=np.array(ys), category=np.array(cats))
    print(f"{a.out}: {len(ys)} parts")


def train_command(a):
    import torch
    import torch.nn as nn

    torch.manual_seed(a.seed)

    def load(path):
        z = np.load(path)
        return torch.tensor(z["x"].astype(np.float32)), torch.tensor(z["y"]), z["category"]

    class Probe(nn.Module):
        def __init__(self):
            super().__init__()
            conv = lambda i, o: [nn.Conv2d(i, o, 3, padding=1), nn.GELU()]
            self.cnn = nn.Sequential(*conv(3, 32), nn.MaxPool2d(2), *conv(32, 64), nn.MaxPool2d(2),
                                     *conv(64, 64), nn.AdaptiveAvgPool2d(1))
            self.mlp = nn.Sequential(nn.Linear(128, 64), nn.GELU(), nn.Linear(64, 1))

        def forward(self, x):
            b, v = x.shape[:2]
            f = self.cnn(x.reshape(b * v, 3, CROP, CROP)).reshape(b, v, 64)
            return self.mlp(torch.cat([f.mean(1), f.max(1).values], 1)).squeeze(1)

    x, y, _ = load(a.train)
    net, n, batch = Probe(), len(y), 64
    opt = torch.optim.AdamW(net.parameters(), a.lr, weight_decay=1e-4)
    steps = a.epochs * ((n + batch - 1) // batch)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, a.lr, total_steps=steps)
    for epoch in range(a.epochs):
        net.train()
        total, order = 0.0, torch.randperm(n)
        for i in range(0, n, batch):
            j = order[i : i + batch]
            loss = nn.functional.binary_cross_entropy_with_logits(net(x[j]), y[j].float())
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += loss.item() * len(j)
        print(f"epoch {epoch}: training loss {total / n:.4f}", flush=True)
    net.eval()
    for path in a.eval:
        ex, ey, cats = load(path)
        with torch.no_grad():
            right = ((net(ex) > 0).long() == ey).numpy()
        storage = cats == "storage"
        print(f"{path}: type accuracy per part {right.mean():.3f}, storage {right[storage].mean():.3f} ({storage.sum()} parts)")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(required=True)
    c = sub.add_parser("crops", help="crop every movable part's box in every view")
    c.add_argument("data")
    c.add_argument("out")
    c.add_argument("--bench", help="an `art benchmark` folder: crop its predicted boxes")
    c.add_argument("--jitter", type=float, default=0.0, help="σ of the box-centre noise")
    c.add_argument("--size-jitter", type=float, default=0.0, help="σ of the log box-size noise")
    c.add_argument("--seed", type=int, default=0)
    c.set_defaults(run=crops_command)
    t = sub.add_parser("train", help="train the probe, then score it on crop files")
    t.add_argument("train")
    t.add_argument("eval", nargs="*")
    t.add_argument("--epochs", type=int, default=12)
    t.add_argument("--lr", type=float, default=2e-3)
    t.add_argument("--seed", type=int, default=0)
    t.set_defaults(run=train_command)
    a = p.parse_args()
    a.run(a)


if __name__ == "__main__":
    main()
