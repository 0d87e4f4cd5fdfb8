#!/usr/bin/env python3
"""State-awareness of a model: does a state's predicted joint value come from
that state's images, or from the state index?

Every sample of a split (two states) is reconstructed as it is and with the
`state` labels of its frames swapped (a capture beside it whose
transforms.json points at the same image files). For each movable part
(prediction slot k against true part k, the part order rule) it takes the
change of the joint value from state 0 to state 1 and prints the correlation
of the predicted change with the true one, and with the prediction on the
swapped capture: a model that reads each state from its own images swaps
its predictions (correlation near -1); a state-blind one does not (+1).

Usage: scripts/analysis/state_swap.py WEIGHTS DATA WORK [ART_BINARY]
(e.g. weights/tiny runs/data-val /tmp/swap target/release/art).
"""
import json
import os
import subprocess
import sys


def swapped_capture(sample, out):
    """A capture of `sample` with states 0 and 1 exchanged, in `out`."""
    t = json.load(open(os.path.join(sample, "transforms.json")))
    rel = os.path.relpath(sample, out)
    for f in t["frames"]:
        if f["state"] not in (0, 1):
            sys.exit(f"{sample}/transforms.json: frame state {f['state']}: two states expected")
        f["state"] = 1 - f["state"]
        for key in ("file_path", "mask_path", "depth_path", "partmask_path"):
            if key in f:
                f[key] = os.path.join(rel, f[key])
        if "part_paths" in f:
            f["part_paths"] = [os.path.join(rel, p) for p in f["part_paths"]]
    os.makedirs(out, exist_ok=True)
    json.dump(t, open(os.path.join(out, "transforms.json"), "w"))


def predicted_values(art, weights, capture, out):
    if not os.path.isfile(os.path.join(out, "parts.json")):
        cmd = [art, "reconstruct", capture, "--weights", weights, "--mesh-res", "8", "-o", out]
        subprocess.run(cmd, check=True, capture_output=True)
    return [p["values"] for p in json.load(open(os.path.join(out, "parts.json")))["parts"][1:]]


def corr(x, y):
    n = len(x)
    mx, my = sum(x) / n, sum(y) / n
    sxy = sum((a - mx) * (b - my) for a, b in zip(x, y))
    sxx = sum((a - mx) ** 2 for a in x)
    syy = sum((b - my) ** 2 for b in y)
    return sxy / (sxx * syy) ** 0.5


def main():
    if len(sys.argv) not in (4, 5):
        sys.exit(__doc__)
    weights, data, work = (os.path.abspath(a) for a in sys.argv[1:4])
    art = os.path.abspath(sys.argv[4]) if len(sys.argv) == 5 else "target/release/art"
    rows = []
    for name in sorted(os.listdir(data)):
        sample = os.path.join(data, name)
        if not os.path.isfile(os.path.join(sample, "gt", "parts.json")):
            continue
        swapped = os.path.join(work, "captures", name)
        swapped_capture(sample, swapped)
        a = predicted_values(art, weights, sample, os.path.join(work, "rec", name))
        b = predicted_values(art, weights, swapped, os.path.join(work, "rec", name + "_swapped"))
        truth = json.load(open(os.path.join(sample, "gt", "parts.json")))["parts"][1:]
        for pa, pb, g in zip(a, b, truth):
            rows.append((pa[0] - pa[1], pb[0] - pb[1], g["values"][0] - g["values"][1]))
    if len(rows) < 2:
        sys.exit(f"{data}: fewer than two movable parts")
    da, db, dg = zip(*rows)
    print(json.dumps({
        "weights": weights,
        "movable_parts": len(rows),
        "corr_predicted_vs_true_change": round(corr(da, dg), 3),
        "corr_predicted_vs_swapped_change": round(corr(da, db), 3),
        "mean_abs_predicted_change": round(sum(abs(x) for x in da) / len(da), 3),
        "mean_abs_true_change": round(sum(abs(x) for x in dg) / len(dg), 3),
    }))


if __name__ == "__main__":
    main()
