#!/usr/bin/env python3
"""Where a reconstruction's Chamfer distance comes from (docs/experiments.md,
"Per-part depth and the meshing budget"): per part, at rest, in the object
frame, the mean squared distance of 10,000 points on the predicted mesh to
the true part's surface and the converse, and optionally a slice through one
part's meshes (inside/outside on a grid, predicted beside true), which shows
walls that are missing or cavities filled.

Not part of the tool (needs numpy, scipy and trimesh from PyPI):

  scripts/analysis/part_chamfer.py SAMPLE RECON [RECON ...]
  scripts/analysis/part_chamfer.py SAMPLE RECON --slice PART Z
"""
import argparse
import glob

import numpy as np
import trimesh
from scipy.spatial import cKDTree


def load(path):
    mesh = trimesh.load(path, force="mesh")
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return mesh


def part_chamfer(sample, recon, k, n=10000):
    pred, true = load(f"{recon}/meshes/part_{k}.obj"), load(f"{sample}/gt/meshes/part_{k}.obj")
    a = trimesh.sample.sample_surface(pred, n, seed=0)[0]
    b = trimesh.sample.sample_surface(true, n, seed=0)[0]
    return float(np.mean(cKDTree(b).query(a)[0] ** 2)), float(np.mean(cKDTree(a).query(b)[0] ** 2))


def slice_rows(mesh, z, xs, ys):
    points = np.array([[x, y, z] for y in ys for x in xs])
    inside = mesh.contains(points).reshape(len(ys), len(xs))
    return ["".join("#" if v else "." for v in row) for row in inside]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sample", help="dataset sample folder (gt/meshes/)")
    ap.add_argument("recon", nargs="+", help="reconstruction folders (meshes/)")
    ap.add_argument("--slice", nargs=2, metavar=("PART", "Z"), help="print a slice at height Z")
    a = ap.parse_args()
    parts = len(glob.glob(f"{a.sample}/gt/meshes/part_*.obj"))
    for recon in a.recon:
        print(recon)
        for k in range(parts):
            ab, ba = part_chamfer(a.sample, recon, k)
            print(f"  part {k}: prediction -> truth {ab:.4f}, truth -> prediction {ba:.4f}")
        if a.slice:
            k, z = int(a.slice[0]), float(a.slice[1])
            xs, ys = np.linspace(-0.6, 0.6, 48), np.linspace(-0.6, 0.6, 48)
            true = slice_rows(load(f"{a.sample}/gt/meshes/part_{k}.obj"), z, xs, ys)
            pred = slice_rows(load(f"{recon}/meshes/part_{k}.obj"), z, xs, ys)
            print(f"  part {k} at z = {z} (rows: y from -0.6, the front, to 0.6; truth | prediction)")
            for t, p in zip(true, pred):
                print(f"  {t} | {p}")


if __name__ == "__main__":
    main()
