"""Compare two result folders' CSV files column by column: every numeric column must agree to
TOL of its largest magnitude (text columns exactly). Usage: compare_csv.py DIR_A DIR_B TOL.
Prints the worst column-relative difference; exits 1 when a file is missing or differs."""
import csv
import pathlib
import sys

a_dir, b_dir, tol = pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]), float(sys.argv[3])
worst, where, files = 0.0, "", 0
for fa in sorted(a_dir.rglob("*.csv")):
    fb = b_dir / fa.relative_to(a_dir)
    if not fb.exists():
        sys.exit(f"missing {fb}")
    ra, rb = list(csv.reader(fa.open())), list(csv.reader(fb.open()))
    if ra[0] != rb[0] or len(ra) != len(rb):
        sys.exit(f"{fa.relative_to(a_dir)}: header or row count differs")
    files += 1
    for j, name in enumerate(ra[0]):
        diff, scale = 0.0, 0.0
        for x, y in zip(ra[1:], rb[1:]):
            try:
                u, v = float(x[j]), float(y[j])
            except ValueError:
                if x[j] != y[j]:
                    sys.exit(f"{fa.relative_to(a_dir)} {name}: {x[j]!r} != {y[j]!r}")
                continue
            if u != v:
                diff = max(diff, abs(u - v))
            scale = max(scale, abs(u), abs(v))
        rel = diff / scale if scale > 0 else 0.0
        if rel > worst:
            worst, where = rel, f"{fa.relative_to(a_dir)} {name}"
print(f"{files} CSV files, worst column-relative difference {worst:.3g} ({where or 'none'})")
sys.exit(0 if worst <= tol else 1)
