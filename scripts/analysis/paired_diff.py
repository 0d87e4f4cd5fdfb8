#!/usr/bin/env python3
"""Model minus mean prior on one metric of an `art benchmark` run, paired by
sample, with a bootstrap 95 % interval: is a difference between the two
larger than the draw of the split's samples?

Reads BENCH/metrics.jsonl (one line per sample with "model" and "baseline"
metric objects), keeps the samples where both values are defined, and prints
their count, the mean paired difference, its standard error and the 2.5th and
97.5th percentiles of the mean over 4,000 resamples (seeded, so the same run
gives the same interval).

Usage: scripts/analysis/paired_diff.py BENCH [METRIC]   (METRIC: motion_type_acc)
"""
import json
import math
import random
import sys


def main():
    if len(sys.argv) not in (2, 3):
        sys.exit(__doc__)
    bench = sys.argv[1]
    metric = sys.argv[2] if len(sys.argv) == 3 else "motion_type_acc"
    diffs = []
    path = f"{bench}/metrics.jsonl"
    with open(path) as f:
        for line_no, line in enumerate(f, 1):
            row = json.loads(line)
            try:
                m, b = row["model"][metric], row["baseline"][metric]
            except KeyError as e:
                sys.exit(f"{path}:{line_no}: no field {e}")
            if m is not None and b is not None:
                diffs.append(m - b)
    n = len(diffs)
    if n < 2:
        sys.exit(f"{path}: {n} samples with {metric} defined for both; need 2")
    mean = sum(diffs) / n
    sd = math.sqrt(sum((d - mean) ** 2 for d in diffs) / (n - 1))
    rng = random.Random(0)
    means = sorted(sum(rng.choice(diffs) for _ in range(n)) / n for _ in range(4000))
    lo, hi = means[int(0.025 * 4000)], means[int(0.975 * 4000) - 1]
    print(f"{metric}: {n} samples, model - prior {mean:+.4f} "
          f"(se {sd / math.sqrt(n):.4f}), bootstrap 95% [{lo:+.4f}, {hi:+.4f}]")


if __name__ == "__main__":
    main()
