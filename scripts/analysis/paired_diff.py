#!/usr/bin/env python3
"""One result minus another on one metric of an `art benchmark` run, paired
by sample, with a bootstrap 95 % interval: is a difference between the two
larger than the draw of the split's samples?

Reads BENCH/metrics.jsonl (one line per sample with "model", "baseline" and,
after `--refine`, "refined" metric objects), keeps the samples where both
values are defined, and prints their count, the mean paired difference, its
standard error and the 2.5th and 97.5th percentiles of the mean over 4,000
resamples (seeded, so the same run gives the same interval).

Usage: scripts/analysis/paired_diff.py BENCH [METRIC] [--pair A,B] [--category C]
  METRIC      default motion_type_acc
  --pair A,B  A minus B, each one of model, baseline, refined
              (default model,baseline: the model against the mean prior;
              refined,model: the refinement against the feed-forward)
  --category  only the samples of that category
"""
import json
import math
import random
import sys


def main():
    args = sys.argv[1:]
    opts = {}
    for flag in ("--pair", "--category"):
        if flag in args:
            i = args.index(flag)
            if i + 1 >= len(args):
                sys.exit(__doc__)
            opts[flag] = args[i + 1]
            del args[i:i + 2]
    if len(args) not in (1, 2):
        sys.exit(__doc__)
    bench = args[0]
    metric = args[1] if len(args) == 2 else "motion_type_acc"
    a, b = opts.get("--pair", "model,baseline").split(",")
    category = opts.get("--category")
    diffs = []
    path = f"{bench}/metrics.jsonl"
    with open(path) as f:
        for line_no, line in enumerate(f, 1):
            row = json.loads(line)
            if category is not None and row.get("category") != category:
                continue
            try:
                x, y = row[a][metric], row[b][metric]
            except (KeyError, TypeError) as e:
                sys.exit(f"{path}:{line_no}: no {a} or {b} {metric} ({e})")
            if x is not None and y is not None:
                diffs.append(x - y)
    n = len(diffs)
    if n < 2:
        sys.exit(f"{path}: {n} samples with {metric} defined for both; need 2")
    mean = sum(diffs) / n
    sd = math.sqrt(sum((d - mean) ** 2 for d in diffs) / (n - 1))
    rng = random.Random(0)
    means = sorted(sum(rng.choice(diffs) for _ in range(n)) / n for _ in range(4000))
    lo, hi = means[int(0.025 * 4000)], means[int(0.975 * 4000) - 1]
    print(f"{metric}: {n} samples, {a} - {b} {mean:+.4f} "
          f"(se {sd / math.sqrt(n):.4f}), bootstrap 95% [{lo:+.4f}, {hi:+.4f}]")


if __name__ == "__main__":
    main()
