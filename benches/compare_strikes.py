#!/usr/bin/env python3
"""Compare two strike tables (strikes.csv of `wip analyze`) row by row.

    benches/compare_strikes.py A/strikes.csv B/strikes.csv [--y0-m 1e-7] [--e-rel 1e-6]

The rows must be the same strikes (run_id, file, strike, t0_s, t_se_s) with the same class and
reason. Per numeric column it prints how many rows differ and the largest absolute and relative
difference; per `shoot_iters` the histogram of B - A. Exit status 1 if the strikes or classes
differ, or `y0_m` differs by more than --y0-m (m) or an energy column (`e_*_j`) by more than
--e-rel (relative); 0 otherwise.
"""
import argparse
import csv
import sys
from collections import Counter

KEYS = ["run_id", "file", "strike", "t0_s", "t_se_s", "class", "reason"]


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def num(s):
    return None if s == "" else float(s)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("a")
    ap.add_argument("b")
    ap.add_argument("--y0-m", type=float, default=1e-7)
    ap.add_argument("--e-rel", type=float, default=1e-6)
    args = ap.parse_args()
    a, b = read(args.a), read(args.b)
    ok = True
    if len(a) != len(b):
        print(f"row counts differ: {len(a)} vs {len(b)}")
        return 1
    keys_differ = sum(1 for x, y in zip(a, b) if any(x[k] != y[k] for k in KEYS))
    print(f"{len(a)} rows; rows whose strike, times, class or reason differ: {keys_differ}")
    ok &= keys_differ == 0
    classes = Counter(r["class"] for r in a)
    print("classes:", dict(classes))
    cols = [c for c in a[0] if c not in KEYS and c != "shoot_iters"]
    print(f"{'column':<14} {'rows differ':>11} {'max |diff|':>12} {'max rel':>12}")
    for c in cols:
        n, dmax, rmax = 0, 0.0, 0.0
        for x, y in zip(a, b):
            u, v = num(x[c]), num(y[c])
            if (u is None) != (v is None):
                print(f"{c}: defined in one table only at strike {x['strike']}")
                ok = False
                continue
            if u is None or u == v:
                continue
            n += 1
            d = abs(u - v)
            dmax = max(dmax, d)
            rmax = max(rmax, d / max(abs(u), abs(v)))
        print(f"{c:<14} {n:>11} {dmax:>12.3e} {rmax:>12.3e}")
        if c == "y0_m" and dmax > args.y0_m:
            ok = False
        if c.startswith("e_") and c.endswith("_j") and rmax > args.e_rel:
            ok = False
    its = Counter()
    for x, y in zip(a, b):
        u, v = x["shoot_iters"], y["shoot_iters"]
        if u != "" and v != "":
            its[int(v) - int(u)] += 1
        elif u != v:
            print(f"shoot_iters defined in one table only at strike {x['strike']}")
            ok = False
    print("shoot_iters B - A:", dict(sorted(its.items())))
    print("within tolerances" if ok else "NOT within tolerances")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
