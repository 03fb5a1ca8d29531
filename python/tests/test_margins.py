"""quadctl.margins / loop_margins against closed forms and python-control (docs/robustness.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import quadctl
from conftest import CASE2, ROOT

control = pytest.importorskip("control")

CRAZYFLIE = ROOT / "scenarios" / "crazyflie-hover-gust.toml"


def channel_loop(loop, i):
    """The scalar loop at channel i with the others closed, as a python-control system."""
    a, b, k, dt = loop["A"], loop["B"], loop["K"], loop["dt"]
    others = [j for j in range(b.shape[1]) if j != i]
    ai = a - b[:, others] @ k[others, :]
    return control.ss(ai, b[:, [i]], k[[i], :], 0, dt)


def test_first_order_loop_closed_form():
    # L = k/(s + a): ω_c = √(k² − a²), PM = 180° − atan(ω_c/a), delay PM/ω_c, gains (0, ∞).
    k, a = 5.0, 1.0
    p = quadctl.loop_margins([[-a]], [[1.0]], [[k]])
    c = p["channels"][0]
    wc = math.sqrt(k * k - a * a)
    pm = 180.0 - math.degrees(math.atan(wc / a))
    assert c["wcp"] == pytest.approx(wc, rel=1e-9)
    assert c["pm"] == pytest.approx(pm, abs=1e-8)
    assert c["dm"] == pytest.approx(math.radians(pm) / wc, rel=1e-9)
    assert c["gain_margin"] == [0.0, None] and c["gm"] == math.inf
    # And python-control agrees on the same loop.
    gm, pmc, _sm, _wpc, wgc, _ = control.stability_margins(control.ss([[-a]], [[1.0]], [[k]], 0))
    assert pmc == pytest.approx(c["pm"], abs=1e-6) and wgc == pytest.approx(wc, rel=1e-6)


def test_sampled_integrator_closed_form():
    # x⁺ = x + T u, u = −k x: stable for gains in (0, 2/(kT)), the crossing at z = −1.
    k, t = 10.0, 0.01
    c = quadctl.loop_margins([[1.0]], [[t]], [[k]], dt=t)["channels"][0]
    assert c["gm_lower"] == 0.0
    assert c["gm"] == pytest.approx(2.0 / (k * t), rel=1e-9)
    assert c["wcg"] == pytest.approx(math.pi / t, rel=1e-12)


def test_lqr_loop_is_quadctl_lqr_and_matches_stability_margins():
    m = quadctl.margins(quadctl.Scenario.load(CASE2), "lqr")
    assert list(m) == ["lqr"]
    p = m["lqr"]
    loop = p["loop"]
    assert loop["dt"] == 0.0
    g = quadctl.gains(CASE2)
    k, _s, _e = quadctl.lqr(g.A, g.B, g.Q, g.R)
    np.testing.assert_allclose(loop["K"], k, rtol=1e-7, atol=1e-9 * np.abs(k).max())
    np.testing.assert_allclose(loop["B"], g.B, atol=1e-9)
    omega = np.logspace(-4, 4, 801)
    for i, c in enumerate(p["channels"]):
        sys = channel_loop(loop, i)
        # On the frequency response (python-control's polynomial method needs a minimal
        # realization, and minreal needs slycot).
        frd = control.frd(sys, np.logspace(-3, 2, 3001), smooth=True)
        gms, pms, _sms, wpcs, wgcs, _ = control.stability_margins(frd, returnall=True)
        # The phase margin and its crossover: python-control's smallest |PM|.
        j = int(np.argmin(np.abs(pms)))
        assert c["pm"] == pytest.approx(pms[j], abs=1e-5), c["input"]
        assert c["wcp"] == pytest.approx(wgcs[j], rel=1e-6), c["input"]
        # LQR guarantees: gains [1/2, ∞) and 60°.
        assert c["gm_lower"] <= 0.5 and c["gm"] == math.inf and c["pm"] >= 60.0
        # The lower gain margin is one of python-control's crossing gains (when positive).
        if c["gm_lower"] > 0:
            assert np.min(np.abs(np.asarray(gms) - c["gm_lower"])) < 1e-6 * c["gm_lower"]
        # The per-loop disk margin: on the grid plus the frequency of our refined peak,
        # python-control's minimum is ours.
        d = c["disk_margin"]
        w = np.sort(np.append(omega, d["frequency_rad_s"]))
        dm, _dgm, dpm = control.disk_margins(sys, w, skew=0.0)
        assert d["alpha"] == pytest.approx(dm, rel=1e-7), c["input"]
        assert d["phase_deg"] == pytest.approx(dpm, rel=1e-6), c["input"]
        # On the bare grid it can only be larger (our peak is refined between grid points).
        dm_grid, _, _ = control.disk_margins(sys, omega, skew=0.0)
        assert d["alpha"] <= dm_grid * (1 + 1e-12)


def test_rigid_body_sampled_loop_matches_stability_margins():
    m = quadctl.margins(CRAZYFLIE, "lqr")
    for label, p in m.items():
        assert p["time_domain"] == "zoh" and p["sample_period_s"] == 0.002
        loop = p["loop"]
        assert loop["dt"] == 0.002
        # python-control's polynomial method is ill-conditioned on this 16-state sampled loop:
        # compare on its frequency response instead (dense grid below Nyquist, smoothed).
        omega = np.logspace(-1, math.log10(math.pi / loop["dt"]), 3001)[:-1]
        for i, c in enumerate(p["channels"]):
            sys = control.frd(channel_loop(loop, i), omega, smooth=True)
            gms, pms, _sms, wpcs, wgcs, _ = control.stability_margins(sys, returnall=True)
            j = int(np.argmin(np.abs(pms)))
            assert c["pm"] == pytest.approx(pms[j], abs=1e-4), (label, c["input"])
            assert c["wcp"] == pytest.approx(wgcs[j], rel=1e-5), (label, c["input"])
            # The upper gain margin is a crossing gain of python-control's.
            assert np.min(np.abs(np.asarray(gms) - c["gm"])) < 1e-5 * c["gm"]
            k = np.argmin(np.abs(np.asarray(gms) - c["gm"]))
            assert c["wcg"] == pytest.approx(wpcs[k], rel=1e-5)


def test_multiloop_disk_margin_matches_python_control():
    pytest.importorskip("slycot")
    m = quadctl.margins(CRAZYFLIE, "lqr")
    p = m["lqr"]
    loop = p["loop"]
    sys = control.ss(loop["A"], loop["B"], loop["K"], 0, loop["dt"])
    nyq = math.pi / loop["dt"]
    d = p["disk_margin"]
    omega = np.sort(np.append(np.logspace(-4, math.log10(nyq), 2000), d["frequency_rad_s"]))
    dm, _dgm, dpm = control.disk_margins(sys, omega, skew=0.0)
    # python-control's μ upper bound (SLICOT AB13MD) on the grid plus our peak frequency: the
    # same α, inside our bracket [alpha, alpha_upper].
    assert d["alpha"] == pytest.approx(dm, rel=1e-6)
    assert d["alpha"] <= dm * (1 + 1e-9) <= d["alpha_upper"] * (1 + 2e-9)
    assert d["phase_deg"] == pytest.approx(dpm, rel=1e-6)


def test_unknown_controller_is_a_value_error():
    with pytest.raises(ValueError, match="no controller"):
        quadctl.margins(CASE2, "nope")
    with pytest.raises(ValueError, match="K has shape"):
        quadctl.loop_margins([[-1.0]], [[1.0]], [[1.0, 2.0]])
