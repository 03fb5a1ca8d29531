"""Flights against the CLI's trajectory.csv and summary.json, gains against the CLI and scipy,
and concurrency."""

from __future__ import annotations

import json
import subprocess
import threading
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

import quadctl
from conftest import CASE1, CASE2


@pytest.fixture(scope="module")
def case2_flights():
    return quadctl.run(quadctl.Scenario.load(CASE2))


def read_csv(path: Path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, dtype=np.float64)
    return header, data


def test_case2_matches_cli_trajectories(case2_flights, case2_cli_run):
    assert list(case2_flights) == ["energy", "lqr"]
    for label, f in case2_flights.items():
        header, data = read_csv(case2_cli_run / label / "trajectory.csv")
        assert f.columns == header == list(quadctl.COLUMNS)
        assert data.shape == (len(f), len(header)) and len(f) == 25001
        # The CSV prints the shortest text that parses back to the same double, so the
        # numbers agree exactly (NaN where a controller has no Lyapunov function).
        for j, name in enumerate(header):
            np.testing.assert_array_equal(f.data[name], data[:, j], err_msg=f"{label}.{name}")


def test_case2_matches_cli_summaries(case2_flights, case2_cli_run):
    for label, f in case2_flights.items():
        summary = json.loads((case2_cli_run / label / "summary.json").read_text())
        assert f.summary == summary
        assert f.metrics == summary["metrics"] and f.metrics  # non-empty
        assert f.status == summary["status"]["kind"] == "ok"
        assert f.end_time == summary["end_time"] == 250.0
        np.testing.assert_array_equal(f.final_state, summary["final_state"])


def test_flight_views(case2_flights):
    f = case2_flights["lqr"]
    n = len(f)
    assert f.t.shape == (n,) and f.t[0] == 0.0 and f.t[-1] == 250.0
    assert f.state.shape == (n, 12) and f.inputs.shape == (n, 4)
    assert f.reference.shape == (n, 6) and f.wind.shape == (n, 3)
    for i, name in enumerate(quadctl.COLUMNS[1:13]):
        np.testing.assert_array_equal(f.state[:, i], f.data[name])
    for i, name in enumerate(("u", "tau_psi", "tau_theta", "tau_phi")):
        np.testing.assert_array_equal(f.inputs[:, i], f.data[name])
    np.testing.assert_array_equal(f.state[-1], f.final_state)
    # The physics, checked independently: the gust blows along +y and peaks at 4.5 m/s, the
    # hover thrust is m g, and the vehicle ends near its set-point (20, 20, 20).
    assert np.max(f.wind[:, 1]) == pytest.approx(4.5)
    assert np.all(f.wind[:, [0, 2]] == 0)
    assert f.inputs[-1, 0] == pytest.approx(9.81, rel=1e-3)
    np.testing.assert_allclose(f.state[-1, :3], [20, 20, 20], atol=1e-2)
    # LQR defines the Lyapunov function eᵀPe: finite and non-negative at every sample.
    assert np.all(np.isfinite(f.data["lyapunov"])) and np.all(f.data["lyapunov"] >= 0)
    assert "Flight(label='lqr'" in repr(f)


def test_max_tilt_is_named_in_degrees(case2_flights):
    # The documented attribute exists, carries its unit in its name, and is in degrees: the
    # largest tilt acos(cos θ cos φ) of the logged states, converted, is at most it (states
    # between logged samples may tilt more) and close to it (the log is dense).
    for f in case2_flights.values():
        assert f.max_tilt_deg == f.summary["max_tilt_deg"]
        theta, phi = f.state[:, 4], f.state[:, 5]
        logged = np.degrees(np.arccos(np.clip(np.cos(theta) * np.cos(phi), -1, 1))).max()
        assert logged <= f.max_tilt_deg * (1 + 1e-12)
        assert logged >= 0.99 * f.max_tilt_deg > 0


def test_to_pandas(case2_flights):
    pd = pytest.importorskip("pandas")
    f = case2_flights["energy"]
    df = f.to_pandas()
    assert isinstance(df, pd.DataFrame)
    assert list(df.columns) == f.columns and len(df) == len(f)
    np.testing.assert_array_equal(df["z"].to_numpy(), f.data["z"])


def test_to_polars(case2_flights):
    pl = pytest.importorskip("polars")
    df = case2_flights["energy"].to_polars()
    assert isinstance(df, pl.DataFrame) and df.columns == list(quadctl.COLUMNS)


def test_controller_selection():
    s = quadctl.Scenario.load(CASE2).set("simulation.duration", 5.0)
    only = quadctl.run(s, controller="lqr")
    assert list(only) == ["lqr"]
    np.testing.assert_array_equal(only["lqr"].state, quadctl.run(s)["lqr"].state)
    # A kind the scenario does not list is flown with its default settings (as the CLI does).
    pp = quadctl.run(s, controller="pole-placement")
    assert list(pp) == ["pole-placement"] and pp["pole-placement"].status == "ok"
    with pytest.raises(ValueError, match="energy, lqr"):
        quadctl.run(s, controller="nope")
    with pytest.raises(TypeError):
        quadctl.run(s, controller=3)  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        quadctl.run(42)  # type: ignore[arg-type]
    # A path is accepted as well.
    assert list(quadctl.run(CASE2, controller="lqr")) == ["lqr"]


def test_diverging_flight_reports_its_status():
    # An unstable pole-placement design on purpose: the run must end early and say so.
    # An unstable (x, θ) channel: the pitch grows until the singularity guard stops the run.
    s = quadctl.Scenario.load(CASE1).with_overrides(
        {
            "controllers[1].allow_unstable": True,
            "controllers[1].poles.x": [0.5, -1.0, -1.2, -1.4],
        }
    )
    f = quadctl.run(s, controller="pole-placement")["pole-placement"]
    assert f.status == "singularity" and f.end_time < 250.0
    assert f.summary["status"]["kind"] == f.status and f.status_message
    assert len(f) < 25001 and f.t[-1] == pytest.approx(f.end_time)
    # The last logged state is the one past the guard (85°), and the status names its pitch.
    assert abs(f.state[-1, 4]) > np.radians(85) and f.final_state[4] == f.state[-1, 4]
    assert f.summary["status"]["theta"] == f.state[-1, 4]


def test_gains_match_cli_and_scipy(cli):
    for path in (CASE1, CASE2):
        g = quadctl.gains(quadctl.Scenario.load(path))
        out = subprocess.run(
            [str(cli), "gains", "--scenario", str(path), "--format", "json"],
            capture_output=True, text=True, check=True,
        )
        j = json.loads(out.stdout)
        np.testing.assert_array_equal(g.P, np.array(j["P"]))
        np.testing.assert_array_equal(g.K, np.array(j["K"]))
        np.testing.assert_array_equal(g.pole_placement_K, np.array(j["pole_placement_K"]))
        np.testing.assert_array_equal(g.poles.real, [p[0] for p in j["closed_loop_poles"]])
        P, K, poles = g  # unpacks as (P, K, poles)
        xs = scipy.linalg.solve_continuous_are(g.A, g.B, g.Q, g.R)
        assert np.linalg.norm(P - xs) / np.linalg.norm(xs) < 1e-10
        np.testing.assert_allclose(K, np.linalg.solve(g.R, g.B.T @ P), rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(
            np.sort_complex(poles), np.sort_complex(np.linalg.eigvals(g.A - g.B @ K)), rtol=1e-9
        )
        assert g.residual < 1e-13


def test_gains_pole_placement_places_the_scenario_poles():
    g = quadctl.gains(CASE1)
    ev = np.sort_complex(np.linalg.eigvals(g.A - g.B @ g.pole_placement_K))
    want = np.sort_complex(np.array([-1, -2, -1, -2] + [-0.8, -1.0, -1.2, -1.4] * 2, dtype=complex))
    np.testing.assert_allclose(ev, want, rtol=1e-6, atol=1e-6)


def test_two_threads_fly_concurrently_as_sequentially():
    s = quadctl.Scenario.load(CASE2).set("simulation.duration", 120.0)
    t2 = s.set("wind.peak", 7.0)
    sequential = [quadctl.run(s), quadctl.run(t2)]
    results: list = [None, None]
    errors: list = []

    def work(i, sc):
        try:
            results[i] = quadctl.run(sc)
        except BaseException as e:  # pragma: no cover - reported below
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i, sc)) for i, sc in enumerate((s, t2))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    for seq, par in zip(sequential, results):
        assert list(seq) == list(par) == ["energy", "lqr"]
        for label in seq:
            for name in quadctl.COLUMNS:
                np.testing.assert_array_equal(seq[label].data[name], par[label].data[name])
            assert seq[label].summary == par[label].summary
    # The two scenarios differ, so equal results are not vacuous.
    assert not np.array_equal(sequential[0]["lqr"].state, sequential[1]["lqr"].state)


def test_lqr_flight_matches_an_independent_numpy_model():
    # examples/python/benchmark.py writes the model of docs/model.md §2 (paper thrust model),
    # the gust and quadratic drag of §7 and the LQR law in plain numpy with its own RK4. The
    # flight covers the gust's onset (100 s) so wind and drag are exercised.
    import importlib.util

    from conftest import ROOT

    spec = importlib.util.spec_from_file_location("benchmark", ROOT / "examples" / "python" / "benchmark.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    s = quadctl.Scenario.load(CASE2).set("simulation.duration", 106.0)
    f = quadctl.run(s, controller="lqr")["lqr"]
    xs = bench.numpy_flight(quadctl.gains(s).K, duration=106.0)
    assert xs.shape == f.state.shape
    assert np.max(f.wind[:, 1]) > 0.5  # the gust has started
    np.testing.assert_allclose(f.state, xs, rtol=0, atol=1e-11)


def test_ctrl_c_interrupts_a_long_flight_quickly():
    # A 2e7-step flight takes several seconds; an interrupt 0.3 s in must end it well before
    # (without the check the interrupt surfaced only when the flight ended).
    import _thread
    import time

    s = quadctl.Scenario.load(CASE2).set("simulation.duration", 200000.0).set(
        "simulation.log_stride", 1000
    )
    timer = threading.Timer(0.3, _thread.interrupt_main)
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        quadctl.run(s, "lqr")
    assert time.monotonic() - start < 2.0
    # The next flight runs normally.
    assert quadctl.run(quadctl.Scenario.load(CASE2).set("simulation.duration", 1.0), "lqr")


def test_a_log_too_large_for_memory_raises_memory_error():
    # Under a 2 GB address-space cap a 5e6-row log cannot be held: MemoryError, and the
    # interpreter goes on (run in a child so the cap does not touch this process).
    code = f"""
import resource, quadctl
resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))
s = quadctl.Scenario.load({str(CASE2)!r}).set("simulation.duration", 50000.0)
try:
    quadctl.run(s, "lqr")
except MemoryError as e:
    print("memory error:", e)
print("alive")
"""
    import sys

    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert "memory error" in p.stdout and "alive" in p.stdout, p.stdout + p.stderr
