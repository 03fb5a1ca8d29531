#!/usr/bin/env python3
"""The paper's case 2 from Python: hover at (20, 20, 20) m in a 4.5 m/s lateral gust, the
energy-based controller against LQR (docs/model.md §6.2, claim 4 of §6.3).

    python examples/python/case2_comparison.py                 # table + case2_comparison.png
    python examples/python/case2_comparison.py --k-e 10 --peak 9 --out /tmp/c2

Prints the metrics of both flights side by side (as in each flight's summary.json) and, when
matplotlib is installed, plots position, attitude and wind against time (the layout of the
paper's Figs. 8-11) into OUT/case2_comparison.png.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import quadctl

ROOT = Path(__file__).resolve().parents[2]
CASE2 = ROOT / "scenarios" / "paper-case2-wind-gust.toml"

ROWS = [
    ("max position deviation during the gust (m)", "max_position_deviation_during_gust"),
    ("max position deviation before the gust (m)", "max_position_deviation_before_gust"),
    ("rms position error (m)", "rms_position_error"),
    ("max position error (m)", "max_position_error"),
    ("final position error (m)", "final_position_error"),
    ("max |thrust - m g| (N)", "max_abs_thrust_deviation"),
    ("cost J", "cost_j"),
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", default=str(CASE2), help="scenario file (default: case 2)")
    ap.add_argument("--k-e", type=float, help="override the energy gain controllers[0].k_e")
    ap.add_argument("--peak", type=float, help="override the gust peak wind.peak (m/s)")
    ap.add_argument("--out", default=".", help="folder for the figure (default: .)")
    a = ap.parse_args()

    s = quadctl.Scenario.load(a.scenario)
    overrides = {}
    if a.k_e is not None:
        overrides["controllers[0].k_e"] = a.k_e
    if a.peak is not None:
        overrides["wind.peak"] = a.peak
    if overrides:
        s = s.with_overrides(overrides)

    flights = quadctl.run(s)
    labels = list(flights)
    print(f"{s.name}: {', '.join(f'{k} ({f.status}, {len(f)} samples)' for k, f in flights.items())}")
    width = max(len(r[0]) for r in ROWS)
    print(f"{'':{width}}  " + "  ".join(f"{lab:>12}" for lab in labels))
    for title, key in ROWS:
        vals = [flights[lab].metrics.get(key) if flights[lab].metrics else None for lab in labels]
        cells = ["{:>12.4f}".format(v) if isinstance(v, (int, float)) else f"{'-':>12}" for v in vals]
        print(f"{title:{width}}  " + "  ".join(cells))
    if {"energy", "lqr"} <= set(labels):
        e = flights["energy"].metrics.get("max_position_deviation_during_gust")
        q = flights["lqr"].metrics.get("max_position_deviation_during_gust")
        if e is not None and q:
            print(f"energy / LQR deviation during the gust: {e / q:.3f}")

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("matplotlib is not installed: no figure (pip install matplotlib)")
        return
    fig, axes = plt.subplots(4, 1, figsize=(9, 11), sharex=True)
    for lab, f in flights.items():
        axes[0].plot(f.t, f.data["y"], label=f"y, {lab}")
        axes[0].plot(f.t, f.data["x"], "--", label=f"x, {lab}")
        axes[1].plot(f.t, f.data["z"], label=lab)
        axes[2].plot(f.t, np.degrees(f.data["phi"]), label=f"φ, {lab}")
        axes[2].plot(f.t, np.degrees(f.data["theta"]), "--", label=f"θ, {lab}")
    first = next(iter(flights.values()))
    axes[3].plot(first.t, first.data["wind_y"], color="k")
    axes[0].set_ylabel("position (m)")
    axes[1].set_ylabel("z (m)")
    axes[2].set_ylabel("angle (deg)")
    axes[3].set_ylabel("wind y (m/s)")
    axes[3].set_xlabel("t (s)")
    for ax in axes[:3]:
        ax.legend(fontsize=8, ncol=2)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{s.name}: energy-based vs LQR")
    fig.tight_layout()
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "case2_comparison.png"
    fig.savefig(path, dpi=110)
    print(f"figure: {path}")


if __name__ == "__main__":
    main()
