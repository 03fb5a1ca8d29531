"""read_study on tables written here, sweep's argument checks, and the Dask example."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import quadctl
from conftest import ROOT, quadctl_binary


def write_runs(d: Path) -> None:
    d.mkdir(parents=True, exist_ok=True)
    (d / "runs.csv").write_text(
        "run,controller,wind.peak,status,max_dev,ok\n"
        "0,energy,1.5,ok,0.25,true\n"
        "1,lqr,1.5,ok,,false\n"
        "2,energy,9,diverged,nan,true\n"
    )


def test_read_study_plain(tmp_path: Path):
    write_runs(tmp_path)
    t = quadctl.read_study(tmp_path)
    assert list(t) == ["run", "controller", "wind.peak", "status", "max_dev", "ok"]
    assert t["run"].dtype == np.int64 and t["run"].tolist() == [0, 1, 2]
    assert t["controller"].tolist() == ["energy", "lqr", "energy"]
    assert t["wind.peak"].dtype == np.float64 and t["wind.peak"].tolist() == [1.5, 1.5, 9.0]
    assert t["max_dev"][0] == 0.25 and np.isnan(t["max_dev"][1]) and np.isnan(t["max_dev"][2])
    assert t["ok"].dtype == bool and t["ok"].tolist() == [True, False, True]


def test_read_study_pandas(tmp_path: Path):
    pd = pytest.importorskip("pandas")
    write_runs(tmp_path)
    df = quadctl.read_study(tmp_path, as_pandas=True)
    assert isinstance(df, pd.DataFrame) and len(df) == 3
    assert df["controller"].tolist() == ["energy", "lqr", "energy"]


def test_read_study_errors(tmp_path: Path):
    with pytest.raises(FileNotFoundError, match="runs.csv"):
        quadctl.read_study(tmp_path)
    (tmp_path / "runs.csv").write_text("a,b\n1,2\n3\n")
    with pytest.raises(ValueError, match="fields"):
        quadctl.read_study(tmp_path)
    (tmp_path / "runs.csv").write_text("")
    with pytest.raises(ValueError, match="empty"):
        quadctl.read_study(tmp_path)
    # A header only: columns with no rows.
    (tmp_path / "runs.csv").write_text("a,b\n")
    t = quadctl.read_study(tmp_path)
    assert list(t) == ["a", "b"] and len(t["a"]) == 0


def test_read_study_refuses_an_incomplete_folder_unless_allowed(tmp_path: Path):
    write_runs(tmp_path)
    (tmp_path / "INCOMPLETE").write_text("interrupted\n")
    with pytest.raises(quadctl.IncompleteStudyError, match="INCOMPLETE"):
        quadctl.read_study(tmp_path)
    with pytest.raises(ValueError, match="interrupted"):
        quadctl.read_study(tmp_path, as_pandas=True)
    with pytest.warns(RuntimeWarning, match="INCOMPLETE"):
        t = quadctl.read_study(tmp_path, allow_incomplete=True)
    assert t["run"].tolist() == [0, 1, 2]


@pytest.mark.parametrize("shard", ["0/3", "4/3", "a/b", "1-3", (0, 2), (3, 2), "1/0", 5])
def test_sweep_rejects_bad_shards(tmp_path: Path, shard):
    with pytest.raises(ValueError, match="shard"):
        quadctl.sweep(tmp_path / "s.toml", tmp_path / "out", shard=shard)


@pytest.mark.parametrize("threads", [0, -1, 1.5])
def test_sweep_rejects_bad_threads(tmp_path: Path, threads):
    with pytest.raises(ValueError, match="threads"):
        quadctl.sweep(tmp_path / "s.toml", tmp_path / "out", threads=threads)


def cli_has_sweep() -> bool:
    exe = quadctl_binary()
    return exe is not None and subprocess.run(
        [str(exe), "sweep", "--help"], capture_output=True
    ).returncode == 0


def test_sweep_without_engine_says_so(tmp_path: Path, monkeypatch):
    if quadctl.HAS_STUDY:
        pytest.skip("built with the studies engine")
    # No binary anywhere: a clear StudyEngineMissing (a NotImplementedError).
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("QUADCTL_BIN", raising=False)
    with pytest.raises(quadctl.StudyEngineMissing, match="study"):
        quadctl.sweep(tmp_path / "s.toml", tmp_path / "out", shard="1/2")
    with pytest.raises(quadctl.StudyEngineMissing):
        quadctl.merge([tmp_path / "a"], tmp_path / "out")
    with pytest.raises(ValueError, match="at least one"):
        quadctl.merge([], tmp_path / "out")


def test_dask_example(tmp_path: Path):
    pytest.importorskip("dask.distributed")
    p = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "python" / "dask_sweep.py"), "--out", str(tmp_path / "d")],
        capture_output=True, text=True, timeout=900,
    )
    out = p.stdout + p.stderr
    first = [line for line in p.stdout.splitlines() if line.startswith("SKIP:")]
    if first:
        assert p.returncode == 0, out
        # It may skip only for the reason that the engine is absent.
        assert not quadctl.HAS_STUDY and not cli_has_sweep(), out
        pytest.skip(first[0])
    assert p.returncode == 0, out
    assert "runs.parquet: merged == single-process" in p.stdout, out
    assert "study.json: merged == single-process" in p.stdout, out
    assert "OK:" in p.stdout, out


TINY_STUDY = """\
name = "tiny"
scenario = {scenario!r}
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
seed = 3
duration = 5.0

[[grid]]
key = "wind.peak"
linspace = [1.0, 5.0, 3]
"""


def test_sweep_and_merge_through_the_engine(tmp_path: Path, monkeypatch):
    if not (quadctl.HAS_STUDY or cli_has_sweep()):
        pytest.skip("no studies engine: neither the `study` feature nor a quadctl with sweep")
    exe = quadctl_binary()
    if exe is not None:
        monkeypatch.setenv("QUADCTL_BIN", str(exe))
    study = tmp_path / "tiny.toml"
    study.write_text(TINY_STUDY.format(scenario=str(ROOT / "scenarios" / "paper-case2-wind-gust.toml")))
    parts = [quadctl.sweep(study, tmp_path / f"part{i}", shard=(i, 2), threads=1) for i in (1, 2)]
    merged = quadctl.merge(parts, tmp_path / "merged")
    single = quadctl.sweep(study, tmp_path / "single", threads=2)
    for name in ("runs.parquet", "study.json"):
        assert (merged / name).read_bytes() == (single / name).read_bytes(), name
    t = quadctl.read_study(merged)
    assert len(t["controller"]) == 6  # 3 grid points x 2 controllers
    assert sorted(set(t["controller"].tolist())) == ["energy", "lqr"]
    with pytest.raises(ValueError):
        quadctl.sweep(tmp_path / "missing.toml", tmp_path / "x")


def test_a_fractional_shard_is_refused():
    from quadctl import _shard_text

    for bad in [(1.5, 2), (1, 2.0), (True, 2), (1, 2, 3), "1.5/2"]:
        with pytest.raises(ValueError, match="shard"):
            _shard_text(bad)
    assert _shard_text((1, 2)) == "1/2"
