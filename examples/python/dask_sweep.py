#!/usr/bin/env python3
"""Run a quadctl study's shards on a Dask cluster, merge them, and check the merged result is
byte-identical to a single-process run.

    python examples/python/dask_sweep.py                     # a LocalCluster of 2 worker processes
    python examples/python/dask_sweep.py --shards 8 --workers 4
    python examples/python/dask_sweep.py --scheduler tcp://head-node:8786 --study studies/x.toml

Each task runs `quadctl sweep STUDY --out DIR/shard-I --shard I/N --threads T` (the in-process
`quadctl.sweep` when the package was built with the studies engine, else the `quadctl` binary:
$QUADCTL_BIN, PATH, or this checkout's target/{release,debug}/quadctl). Then
`quadctl merge DIR/shard-1 ... --out DIR/merged` joins them, and `quadctl sweep STUDY --out
DIR/single` gives the reference: runs.parquet and study.json must be byte-identical.

On a cluster the workers need the same quadctl (binary or Python package) and a shared
filesystem for the study file and the output folders. With dask-jobqueue on Slurm:

    from dask_jobqueue import SLURMCluster
    cluster = SLURMCluster(cores=8, processes=1, memory="8GB", walltime="01:00:00")
    cluster.scale(jobs=16)                       # 16 Slurm jobs, one Dask worker each
    # then pass cluster.scheduler_address as --scheduler, or build the Client in code

Without the studies engine (no `quadctl sweep`) or without dask.distributed, the script prints
a line starting with `SKIP:` and exits 0.
"""

from __future__ import annotations

import argparse
import filecmp
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import List, Optional

ROOT = Path(__file__).resolve().parents[2]
CASE2 = ROOT / "scenarios" / "paper-case2-wind-gust.toml"

#: A small study of case 2 (12 runs of 10 s), written when no --study is given.
SMALL_STUDY = """\
name = "dask-demo"
scenario = {scenario!r}
controllers = ["energy", "lqr"]
compare = ["energy", "lqr"]
seed = 7
duration = 10.0
samples = 2
seed_key = "simulation.seed"

[[grid]]
key = "wind.peak"
linspace = [1.0, 9.0, 3]

[[random]]
key = "vehicle.mass"
dist = "uniform"
low = -0.2
high = 0.2
relative = true
"""


def skip(reason: str) -> None:
    print(f"SKIP: {reason}")
    sys.exit(0)


def find_binary() -> Optional[str]:
    """The quadctl binary: $QUADCTL_BIN, PATH, then this checkout's cargo builds."""
    candidates = [os.environ.get("QUADCTL_BIN"), shutil.which("quadctl")]
    candidates += [str(ROOT / "target" / p / "quadctl") for p in ("release", "debug")]
    for c in candidates:
        if c and os.path.isfile(c) and os.access(c, os.X_OK):
            return c
    return None


def has_sweep(exe: str) -> bool:
    try:
        return subprocess.run([exe, "sweep", "--help"], capture_output=True, timeout=60).returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def in_process_engine() -> bool:
    try:
        import quadctl
    except ImportError:
        return False
    return bool(quadctl.HAS_STUDY)


def run_shard(exe: Optional[str], study: str, out: str, shard: str, threads: int) -> str:
    """One Dask task: one shard of the study into its own folder. Returns the folder."""
    if exe is None:
        import quadctl

        quadctl.sweep(study, out, shard=shard, threads=threads)
    else:
        cmd = [exe, "sweep", study, "--out", out, "--shard", shard, "--threads", str(threads)]
        p = subprocess.run(cmd, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")
    return out


def merge(exe: Optional[str], parts: List[str], out: str) -> None:
    if exe is None:
        import quadctl

        quadctl.merge(parts, out)
        return
    cmd = [exe, "merge", *parts, "--out", out]
    p = subprocess.run(cmd, capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}): {p.stderr.strip()}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", help="the study file (default: a small case-2 study)")
    ap.add_argument("--shards", type=int, default=3, help="number of shards N (default 3)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--threads", type=int, default=1, help="threads per shard (default 1)")
    ap.add_argument("--scheduler", help="a Dask scheduler address instead of a LocalCluster")
    ap.add_argument("--out", help="the output folder (default: a temporary folder, removed)")
    a = ap.parse_args()
    if a.shards < 1 or a.workers < 1 or a.threads < 1:
        ap.error("--shards, --workers and --threads must be >= 1")

    exe: Optional[str]
    if in_process_engine():
        exe = None
    else:
        exe = find_binary()
        if exe is None:
            skip("no quadctl binary (build it with `cargo build --release` or set QUADCTL_BIN)")
        if not has_sweep(exe):
            skip(f"`{exe} sweep --help` fails: this quadctl has no studies engine yet")
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        skip("dask.distributed is not installed (pip install dask distributed)")

    tmp = None if a.out else tempfile.mkdtemp(prefix="quadctl-dask-")
    out = Path(a.out or tmp).resolve()
    out.mkdir(parents=True, exist_ok=True)
    study = a.study
    if study is None:
        study_path = out / "study.toml"
        study_path.write_text(SMALL_STUDY.format(scenario=str(CASE2)))
        study = str(study_path)
    study = str(Path(study).resolve())

    try:
        cluster = None
        if a.scheduler:
            client = Client(a.scheduler)
        else:
            cluster = LocalCluster(
                n_workers=a.workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = Client(cluster)
        print(f"cluster: {client}")
        shards = [f"{i}/{a.shards}" for i in range(1, a.shards + 1)]
        futures = [
            client.submit(run_shard, exe, study, str(out / f"shard-{i}"), s, a.threads, pure=False)
            for i, s in enumerate(shards, start=1)
        ]
        parts = client.gather(futures)
        workers = {addr for addrs in client.who_has(futures).values() for addr in addrs}
        print(f"{len(parts)} shards done on {len(workers) or '?'} worker(s)")
        client.close()
        if cluster is not None:
            cluster.close()

        merged, single = out / "merged", out / "single"
        merge(exe, parts, str(merged))
        run_shard(exe, study, str(single), "1/1", max(a.threads, 1))
        same = True
        for name in ("runs.parquet", "study.json"):
            ok = filecmp.cmp(merged / name, single / name, shallow=False)
            print(f"{name}: merged {'==' if ok else '!='} single-process")
            same &= ok
        if not same:
            print("FAIL: the merged study differs from the single-process run")
            return 1
        try:
            import quadctl

            runs = quadctl.read_study(merged)
            n = len(next(iter(runs.values()))) if runs else 0
            print(f"read_study: {n} rows, columns {', '.join(list(runs)[:6])}, ...")
        except (ImportError, FileNotFoundError):
            pass
        print("OK: the merged result is byte-identical to the single-process run")
        return 0
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
