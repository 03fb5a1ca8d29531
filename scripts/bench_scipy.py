#!/usr/bin/env python3
"""Time quadctl's fast CARE solver and scipy.linalg.solve_continuous_are on the same problems,
in one sitting, and compare relative residuals.

    python3 scripts/bench_scipy.py [--json OUT.json]

Runs `cargo run --release --example care_problems` (which writes the problems, quadctl's
solutions and quadctl's median solve times), then times scipy on the same matrices (median of
repeated solves) and evaluates both solutions with one residual formula (numpy):

    rel = ||A'X + XA - XGX + Q||_F / (||Q||_F + 2||A'X||_F + ||XGX||_F),  G = B R^-1 B'.

Prints a Markdown table. Needs numpy and scipy (pip install numpy scipy).
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
import scipy
import scipy.linalg as sl


def residual(a, b, q, r, x):
    g = b @ np.linalg.solve(r, b.T)
    atx = a.T @ x
    xgx = x @ g @ x
    res = atx + atx.T - xgx + q
    den = np.linalg.norm(q) + 2 * np.linalg.norm(atx) + np.linalg.norm(xgx)
    return np.linalg.norm(res) / den if den > 0 else 0.0


def time_scipy(a, b, q, r, budget=0.3):
    t0 = time.perf_counter()
    sl.solve_continuous_are(a, b, q, r)
    once = max(time.perf_counter() - t0, 1e-7)
    reps = 21
    inner = int(min(max(budget / reps / once, 1), 10000))
    ts = []
    for _ in range(reps):
        t = time.perf_counter()
        for _ in range(inner):
            sl.solve_continuous_are(a, b, q, r)
        ts.append((time.perf_counter() - t) / inner)
    return float(np.median(ts)) * 1e6


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="also write the table as JSON here")
    args = ap.parse_args()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "care_problems.json")
        subprocess.run(
            ["cargo", "run", "-q", "--release", "--example", "care_problems", "--", path],
            cwd=root,
            check=True,
        )
        with open(path) as f:
            doc = json.load(f)
    rows = []
    for e in doc["random"] + [doc["hover"]] + doc["carex"]:
        a, b, q, r = (np.array(e[k], dtype=float) for k in "abqr")
        xs = sl.solve_continuous_are(a, b, q, r)
        xq = np.array(e["x"], dtype=float) if e["x"] is not None else None
        rows.append(
            {
                "name": e["name"],
                "n": e["n"],
                "m": e["m"],
                "quadctl_us": e["quadctl_us"],
                "scipy_us": time_scipy(a, b, q, r),
                "quadctl_residual": residual(a, b, q, r, xq) if xq is not None else float("nan"),
                "scipy_residual": residual(a, b, q, r, xs),
                "rel_diff_x": float(np.linalg.norm(xq - xs) / np.linalg.norm(xs)) if xq is not None else float("nan"),
            }
        )
    print(f"scipy {scipy.__version__}, numpy {np.__version__}, python {sys.version.split()[0]}")
    print()
    print("| problem | n | m | quadctl µs | scipy µs | scipy / quadctl | quadctl residual | scipy residual | ‖X_q − X_s‖/‖X_s‖ |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['name']} | {r['n']} | {r['m']} | {r['quadctl_us']:.1f} | {r['scipy_us']:.1f} | "
            f"{r['scipy_us'] / r['quadctl_us']:.1f} | {r['quadctl_residual']:.1e} | "
            f"{r['scipy_residual']:.1e} | {r['rel_diff_x']:.1e} |"
        )
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    main()
