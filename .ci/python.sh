#!/usr/bin/env bash
# CI for the Python package (python/): lints of the bindings crate, `pip install ./python` into a
# fresh venv (maturin from PyPI as the PEP 517 backend), the pytest suite against the CLI built
# by cargo, the examples, and the README's one-line check. Called by .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=never

echo "== python: cargo clippy -p quadctl-python -- -D warnings"
cargo clippy -p quadctl-python --all-targets -- -D warnings

echo "== python: the CLI the bindings are checked against (cargo build --release --bin quadctl)"
cargo build --release --bin quadctl
export QUADCTL_BIN="$PWD/target/release/quadctl"

VENV="$(mktemp -d)/venv"
echo "== python: a fresh venv at $VENV"
python3 -m venv "$VENV"
PY="$VENV/bin/python"
"$PY" -m pip install --quiet --upgrade pip
"$PY" -m pip install --quiet maturin numpy scipy control pytest pandas dask distributed

echo "== python: pip install ./python"
"$PY" -m pip install ./python

echo "== python: the README check"
got="$(cd / && "$PY" -c 'import quadctl; print(quadctl.lqr([[0,1],[0,0]], [[0],[1]], [[1,0],[0,1]], [[1]])[0])')"
want='[[1.         1.73205081]]'
if [ "$got" != "$want" ]; then
    echo "expected $want, got $got" >&2
    exit 1
fi
echo "$got"

echo "== python: pytest python/tests"
set +e
(cd python/tests && "$PY" -m pytest -q -rs -p no:cacheprovider .)
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
    echo "pytest collected no tests: that is a failure" >&2
    exit 1
fi
if [ "$rc" -ne 0 ]; then
    exit "$rc"
fi

echo "== python: examples"
MPLBACKEND=Agg "$PY" examples/python/case2_comparison.py --out "$(mktemp -d)"
"$PY" examples/python/dask_sweep.py
