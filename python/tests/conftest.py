"""Shared fixtures: the repository root, the CLI binary built by cargo, the shipped scenarios."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
CASE1 = ROOT / "scenarios" / "paper-case1-inspection.toml"
CASE2 = ROOT / "scenarios" / "paper-case2-wind-gust.toml"


def quadctl_binary() -> Path | None:
    """$QUADCTL_BIN, else target/release/quadctl, else target/debug/quadctl."""
    env = os.environ.get("QUADCTL_BIN")
    if env:
        return Path(env)
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "quadctl"
        if p.is_file() and os.access(p, os.X_OK):
            return p
    found = shutil.which("quadctl")
    return Path(found) if found else None


@pytest.fixture(scope="session")
def cli() -> Path:
    """The quadctl binary built by cargo (the CLI the bindings must agree with)."""
    exe = quadctl_binary()
    if exe is None:
        pytest.fail(
            "no quadctl binary: build it with `cargo build --release --bin quadctl` "
            "or set QUADCTL_BIN"
        )
    return exe


@pytest.fixture(scope="session")
def case2_cli_run(cli: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """`quadctl run` of the shipped case 2 into a fresh folder."""
    out = tmp_path_factory.mktemp("case2") / "run"
    p = subprocess.run(
        [str(cli), "run", str(CASE2), "--out", str(out)], capture_output=True, text=True
    )
    assert p.returncode == 0, p.stderr
    return out
