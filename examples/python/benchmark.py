#!/usr/bin/env python3
"""quadctl against the usual Python tools, side by side in one process.

    python examples/python/benchmark.py            # needs scipy; python-control optional

1. ``quadctl.care`` against ``scipy.linalg.solve_continuous_are`` on the paper's 12x4 hover
   problem (case 1 weights) and on a random n = 30 problem.
2. One 250 s case-2 LQR flight through ``quadctl.run`` against the same flight written in numpy:
   a straightforward RK4 loop of the Euler-Lagrange model (docs/model.md §2, paper thrust
   model), the 1-cosine gust and quadratic drag (§7.1, §7.3) and the LQR law u = u_h − K e
   (§4.2), with the gain from ``quadctl.gains``. The two trajectories are compared as well.

Timings are the best of several repeats (wall clock); the machine's load shows in them.
BLAS runs single-threaded (set OPENBLAS_NUM_THREADS etc. yourself to change that): on a small
shared machine a multi-threaded BLAS makes scipy's timings swing by 5x from run to run, and
quadctl's solver does not use BLAS.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import quadctl  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
CASE2 = ROOT / "scenarios" / "paper-case2-wind-gust.toml"


def best(fn, repeats=5, number=1):
    """Best wall time (s) of `number` calls, over `repeats`."""
    out = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        out = min(out, (time.perf_counter() - t0) / number)
    return out


# --- the case-2 flight in numpy --------------------------------------------------------------


def gust(t, onset=100.0, rise=10.0, hold=40.0, fall=10.0, peak=4.5):
    """The 1-cosine gust speed of docs/model.md §7.1."""
    t1, t2 = onset + rise, onset + rise + hold
    t3 = t2 + fall
    if t <= onset or t >= t3:
        return 0.0
    if t < t1:
        return 0.5 * peak * (1.0 - np.cos(np.pi * (t - onset) / rise))
    if t <= t2:
        return peak
    return 0.5 * peak * (1.0 + np.cos(np.pi * (t - t2) / fall))


def derivative(t, x, u, m=1.0, ixx=1.0, iyy=1.0, izz=1.0, g=9.81, rho=1.225, cda=0.2):
    """ẋ of the Euler-Lagrange model (§2), paper thrust model, with quadratic drag."""
    _psi, th, ph = x[3], x[4], x[5]
    psid, thd, phd = x[9], x[10], x[11]
    st, ct, sp, cp = np.sin(th), np.cos(th), np.sin(ph), np.cos(ph)
    d = np.array([-st, ct * sp, ct * cp])
    vrel = np.array([0.0, gust(t), 0.0]) - x[6:9]
    f = 0.5 * rho * cda * np.linalg.norm(vrel) * vrel
    acc = (d * u[0] + f) / m - np.array([0.0, 0.0, g])
    di = iyy - izz
    j = np.array(
        [
            [ixx * st * st + iyy * ct * ct * sp * sp + izz * ct * ct * cp * cp, di * ct * sp * cp, -ixx * st],
            [di * ct * sp * cp, iyy * cp * cp + izz * sp * sp, 0.0],
            [-ixx * st, 0.0, ixx],
        ]
    )
    c2p = cp * cp - sp * sp
    sc = st * ct
    c = np.array(
        [
            [
                ixx * thd * sc - iyy * thd * sc * sp * sp - izz * thd * sc * cp * cp + di * phd * ct * ct * sp * cp,
                ixx * psid * sc - 0.5 * ixx * phd * ct - iyy * psid * sc * sp * sp - izz * psid * sc * cp * cp
                - di * thd * st * sp * cp + 0.5 * di * phd * ct * c2p,
                -0.5 * ixx * thd * ct + di * psid * ct * ct * sp * cp + 0.5 * di * thd * ct * c2p,
            ],
            [
                -ixx * psid * sc + 0.5 * ixx * phd * ct + iyy * psid * sc * sp * sp + izz * psid * sc * cp * cp
                + 0.5 * di * phd * ct * c2p,
                -di * phd * sp * cp,
                0.5 * ixx * psid * ct - di * thd * sp * cp + 0.5 * di * psid * ct * c2p,
            ],
            [
                -0.5 * ixx * thd * ct - di * psid * ct * ct * sp * cp - 0.5 * di * thd * ct * c2p,
                -0.5 * ixx * psid * ct + di * thd * sp * cp - 0.5 * di * psid * ct * c2p,
                0.0,
            ],
        ]
    )
    etad = x[9:12]
    etadd = np.linalg.solve(j, u[1:4] - c @ etad)
    return np.concatenate([x[6:12], acc, etadd])


def numpy_flight(k, duration=250.0, dt=0.01, m=1.0, g=9.81):
    """The case-2 LQR flight: RK4, zero-order hold at every step, reference (20, 20, 20)."""
    steps = int(round(duration / dt))
    x = np.zeros(12)
    ref = np.zeros(12)
    ref[:3] = 20.0
    hover = np.array([m * g, 0.0, 0.0, 0.0])
    out = np.empty((steps + 1, 12))
    out[0] = x
    for i in range(steps):
        t = i * dt
        e = x - ref
        if not -np.pi < e[3] <= np.pi:  # wrap the yaw error to (-π, π]
            e[3] = np.pi - (np.pi - e[3]) % (2 * np.pi)
        u = hover - k @ e
        k1 = derivative(t, x, u)
        k2 = derivative(t + dt / 2, x + dt / 2 * k1, u)
        k3 = derivative(t + dt / 2, x + dt / 2 * k2, u)
        k4 = derivative(t + dt, x + dt * k3, u)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out[i + 1] = x
    return out


def main() -> None:
    import scipy.linalg

    # 1. CARE.
    g = quadctl.gains(ROOT / "scenarios" / "paper-case1-inspection.toml")
    a, b, q, r = g.A, g.B, g.Q, g.R
    tq = best(lambda: quadctl.care(a, b, q, r), repeats=7, number=20)
    ts = best(lambda: scipy.linalg.solve_continuous_are(a, b, q, r), repeats=7, number=20)
    xs = scipy.linalg.solve_continuous_are(a, b, q, r)
    err = np.linalg.norm(quadctl.care(a, b, q, r) - xs) / np.linalg.norm(xs)
    print(f"care 12x4 (paper case 1): quadctl {tq * 1e3:.3f} ms, scipy {ts * 1e3:.3f} ms, "
          f"scipy/quadctl = {ts / tq:.2f}, relative difference {err:.2e}")
    rng = np.random.default_rng(0)
    n, mm = 30, 3
    a = rng.standard_normal((n, n))
    b = rng.standard_normal((n, mm))
    c = rng.standard_normal((n // 2, n))
    q = c.T @ c + 1e-3 * np.eye(n)
    r = np.eye(mm)
    tq = best(lambda: quadctl.care(a, b, q, r), repeats=5, number=3)
    ts = best(lambda: scipy.linalg.solve_continuous_are(a, b, q, r), repeats=5, number=3)
    xs = scipy.linalg.solve_continuous_are(a, b, q, r)
    rel = np.linalg.norm(quadctl.care(a, b, q, r) - xs) / np.linalg.norm(xs)
    print(f"care n=30, m=3 (random):  quadctl {tq * 1e3:.3f} ms, scipy {ts * 1e3:.3f} ms, "
          f"scipy/quadctl = {ts / tq:.2f}, relative difference {rel:.2e}")

    # 2. The 250 s case-2 LQR flight.
    s = quadctl.Scenario.load(CASE2)
    k = quadctl.gains(s).K
    tq = best(lambda: quadctl.run(s, controller="lqr"), repeats=3)
    flight = quadctl.run(s, controller="lqr")["lqr"]
    t0 = time.perf_counter()
    xs = numpy_flight(k)
    tn = time.perf_counter() - t0
    diff = np.max(np.abs(xs - flight.state))
    print(f"case-2 LQR flight, 250 s (25,000 RK4 steps): quadctl.run {tq:.3f} s, numpy {tn:.2f} s, "
          f"numpy/quadctl = {tn / tq:.0f}x; max |state difference| = {diff:.2e}")


if __name__ == "__main__":
    main()
