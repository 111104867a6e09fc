#!/usr/bin/env python3
"""Compares two traces of grpc_step_bench (the same drive on two servers, e.g. the cpu
and cuda backends): the largest difference of each column, absolute and relative to
the column's largest magnitude, step by step and in the final rut. Exits 1 when a
relative difference passes --tolerance (default 1e-3)."""
import argparse
import csv
import sys


def read(path):
    steps, rut = [], []
    with open(path) as f:
        rows = csv.reader(f)
        header = next(rows)
        for row in rows:
            if row[0] == "rut":
                rut.append(float(row[2]))
            else:
                steps.append([float(v) for v in row])
    return header, steps, rut


def main():
    p = argparse.ArgumentParser()
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--tolerance", type=float, default=1e-3)
    args = p.parse_args()
    header, sa, ra = read(args.a)
    _, sb, rb = read(args.b)
    if len(sa) != len(sb) or len(ra) != len(rb):
        print(f"traces differ in length: {len(sa)}/{len(sb)} steps, {len(ra)}/{len(rb)} rut points")
        return 1
    worst = 0.0
    for c in range(2, len(header)):
        diff = max((abs(x[c] - y[c]) for x, y in zip(sa, sb)), default=0.0)
        scale = max((abs(x[c]) for x in sa), default=0.0) or 1.0
        worst = max(worst, diff / scale)
        print(f"{header[c]:>8}: largest difference {diff:.3g} of largest value {scale:.3g} (relative {diff / scale:.2e})")
    diff = max((abs(x - y) for x, y in zip(ra, rb)), default=0.0)
    scale = max((abs(x) for x in ra), default=0.0) or 1.0
    worst = max(worst, diff / scale)
    print(f"     rut: largest difference {diff:.3g} m of deepest {scale:.3g} m (relative {diff / scale:.2e})")
    print(f"worst relative difference {worst:.2e} (tolerance {args.tolerance:g}): {'ok' if worst <= args.tolerance else 'FAILED'}")
    return 0 if worst <= args.tolerance else 1


if __name__ == "__main__":
    sys.exit(main())
