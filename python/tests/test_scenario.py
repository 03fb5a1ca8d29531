"""Scenarios: loading, overrides, TOML values from Python, and every ScenarioError attribute."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import quadctl
from conftest import CASE1, CASE2


def line_col_of(text: str, needle: str) -> tuple[int, int]:
    """1-based line and column of the first occurrence of `needle` (written here, not the core's)."""
    i = text.index(needle)
    line = text.count("\n", 0, i) + 1
    col = i - (text.rfind("\n", 0, i) + 1) + 1
    return line, col


def test_load_case2():
    s = quadctl.Scenario.load(CASE2)
    assert s.name == "paper-case2-wind-gust"
    assert s.controllers == ["energy", "lqr"]
    assert s.kinds == ["energy", "lqr"]
    assert s.duration == 250.0 and s.dt == 0.01 and s.seed == 0
    assert s.file == str(CASE2)
    assert s.to_toml() == CASE2.read_text()
    assert "gust" in s.description
    assert "paper-case2-wind-gust" in repr(s)
    # Loading from a str path and from the text gives the same scenario.
    assert quadctl.Scenario.load(str(CASE2)).hash == s.hash
    t = quadctl.Scenario.from_toml(CASE2.read_text())
    assert t.hash == s.hash and t.file is None


def test_set_returns_a_new_validated_scenario():
    s = quadctl.Scenario.load(CASE2)
    s9 = s.set("wind.peak", 9.0)
    assert s9 is not s and s9.hash != s.hash
    assert "peak = 9.0" in s9.to_toml()
    # The original is unchanged (scenarios are immutable).
    assert s.to_toml() == CASE2.read_text()
    # Same key paths as --set, including array indices; chains compose.
    s2 = s.set("controllers[0].k_e", 5).set("simulation.duration", 20.0)
    assert s2.duration == 20.0
    assert s2.controllers == ["energy", "lqr"]


def test_with_overrides_converts_python_values():
    s = quadctl.Scenario.load(CASE2)
    t = s.with_overrides(
        {
            "wind.peak": np.float64(6.5),  # numpy scalar
            "wind.direction": [1, 0.0, 0],  # list of mixed int/float
            "vehicle.mass": 2,  # int
            "vehicle.thrust_model": "rigid-body",  # str
            "controllers[0].label": "energy-fast",
            "simulation.duration": 30.0,
            "weights.r_diag": np.array([1e4, 1e4, 1e4, 1e4]),  # numpy array
        }
    )
    text = t.to_toml()
    assert t.controllers == ["energy-fast", "lqr"]
    for piece in ("peak = 6.5", "mass = 2", 'thrust_model = "rigid-body"', "direction = [1, 0.0, 0]"):
        assert piece in text, piece
    # A bool: a pole-placement entry that may be unstable.
    p = quadctl.Scenario.load(CASE1).set("controllers[1].allow_unstable", True)
    assert "allow_unstable = true" in p.to_toml()


def test_bad_python_values_are_type_errors():
    s = quadctl.Scenario.load(CASE2)
    with pytest.raises(TypeError, match="TOML value"):
        s.set("wind.peak", object())
    with pytest.raises(TypeError, match="TOML value"):
        s.set("wind.peak", None)
    with pytest.raises(TypeError):
        s.with_overrides({1: 2.0})
    with pytest.raises(ValueError, match="64 bits"):
        s.set("simulation.seed", 2**70)


def test_self_referencing_and_deep_values_raise_instead_of_crashing():
    s = quadctl.Scenario.load(CASE2)
    loop = [1.0]
    loop.append(loop)
    with pytest.raises(ValueError, match="deeper than"):
        s.set("wind.direction", loop)
    d = {}
    d["a"] = d
    with pytest.raises(ValueError, match="deeper than"):
        s.set("metrics", d)
    deep = 0.0
    for _ in range(20_000):
        deep = [deep]
    with pytest.raises(ValueError, match="deeper than 32"):
        s.set("wind.direction", deep)
    # The interpreter is still fine, and a normal value still converts.
    assert s.set("wind.direction", [0.0, 1.0, 0.0]).duration == s.duration


def test_invalid_value_in_text_has_place_and_key():
    text = CASE2.read_text().replace("dt = 0.01", "dt = -0.01")
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.from_toml(text)
    e = info.value
    assert e.key == "simulation.dt"
    assert (e.line, e.column) == line_col_of(text, "-0.01")
    assert e.file is None
    assert e.message == str(e)
    assert f"<string>:{e.line}:{e.column}" in e.message and "simulation.dt" in e.message
    assert e.reason and "\n" not in e.reason


def test_invalid_file_names_the_file(tmp_path: Path):
    bad = tmp_path / "bad.toml"
    text = CASE2.read_text().replace("peak = 4.5", "peak = nan")
    bad.write_text(text)
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.load(bad)
    e = info.value
    assert e.file == str(bad)
    assert e.key == "wind.peak"
    assert (e.line, e.column) == line_col_of(text, "nan")
    assert f"{bad}:{e.line}:{e.column}: `wind.peak`" in e.message.splitlines()[0]
    assert "peak = nan" in e.message  # the offending line is shown


def test_syntax_error_and_unknown_key():
    text = CASE2.read_text().replace("mass = 1.0", "mass = = 1.0")
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.from_toml(text)
    assert info.value.line == line_col_of(text, "mass = =")[0]
    text = CASE2.read_text().replace("mass = 1.0", "mass = 1.0\nmas = 2.0")
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.from_toml(text)
    assert info.value.line == line_col_of(text, "mas = 2.0")[0]
    assert "mas" in str(info.value)
    # An unknown key in `[wind]` (read through its `kind` tag) is placed at the key itself and
    # gets the nearest valid one.
    text = CASE2.read_text().replace("peak = 4.5", "peek = 4.5")
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.from_toml(text)
    assert info.value.key == "wind.peek"
    assert (info.value.line, info.value.column) == line_col_of(text, "peek = 4.5")
    assert "did you mean `peak`?" in str(info.value)
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.from_toml("name = 'x'\n")
    assert info.value.key is not None and "missing" in info.value.reason


def test_invalid_override_names_the_key():
    s = quadctl.Scenario.load(CASE2)
    with pytest.raises(quadctl.ScenarioError) as info:
        s.set("simulation.dt", -1.0)
    e = info.value
    assert e.key == "simulation.dt"
    assert e.file == str(CASE2)
    assert e.line is None and e.column is None  # the override is not in the file
    assert "simulation.dt" in e.message
    with pytest.raises(quadctl.ScenarioError) as info:
        s.set("wind.peek", 1.0)  # unknown key
    assert info.value.key is not None and "peek" in str(info.value)
    with pytest.raises(quadctl.ScenarioError) as info:
        s.set("controllers[5].k_e", 1.0)  # no such entry
    assert info.value.key == "controllers[5].k_e" and "no index 5" in str(info.value)
    with pytest.raises(quadctl.ScenarioError) as info:
        s.set("bad key!", 1.0)  # malformed path
    assert info.value.key == "bad key!"
    with pytest.raises(quadctl.ScenarioError) as info:
        s.with_overrides({"wind.peak": 5.0, "vehicle.mass": -1.0})
    assert info.value.key == "vehicle.mass"


def test_unreadable_files_are_os_errors(tmp_path: Path):
    with pytest.raises(FileNotFoundError) as missing:
        quadctl.Scenario.load(tmp_path / "missing.toml")
    # The path is the error's `filename` and is in its message.
    assert missing.value.filename == str(tmp_path / "missing.toml")
    assert str(tmp_path / "missing.toml") in str(missing.value)
    with pytest.raises(OSError, match="folder"):
        quadctl.Scenario.load(tmp_path)
    latin = tmp_path / "latin1.toml"
    latin.write_bytes(b"name = \"caf\xe9\"\n")
    with pytest.raises(quadctl.ScenarioError) as info:
        quadctl.Scenario.load(latin)
    assert info.value.file == str(latin) and "UTF-8" in str(info.value)
    # The first byte that is not UTF-8 is placed: line 1, column 12 (after `name = "caf`).
    assert (info.value.line, info.value.column) == (1, 12) and info.value.key is None


def test_scenario_is_immutable():
    s = quadctl.Scenario.load(CASE2)
    with pytest.raises(AttributeError):
        s.name = "other"  # type: ignore[misc]
