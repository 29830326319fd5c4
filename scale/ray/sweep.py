#!/usr/bin/env python3
"""Run a sharded microassist bench or sweep on a Ray cluster: one ``ray.remote`` task per shard
runs the ``microassist`` binary (``bench --shard i/N`` or ``sweep --shard i/N``), the driver
gathers the shard folders and calls ``microassist merge``. The binary is the only place the work
is defined; Ray only places the shards. A TPE sweep in R rounds runs R such waves, each starting
from the previous round's merged folder (``--history``).

The run folder must be visible at the same path from every node (a shared filesystem), and so
must the binary, the scenario or sweep file and any ``--models`` folder. A shard whose folder
already holds ``part.json`` is skipped, so rerunning the same command resumes a failed run.

    python scale/ray/sweep.py --binary target/release/microassist --kind bench \
        --input scenarios/paper-full.toml --shards 64 --run-dir /shared/runs/pf \
        --address auto --cpus-per-shard 32

prints one JSON line: the merged folder, the shards run and skipped, and the wall times.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import ray


def shard_command(args: argparse.Namespace, shard: int, out: Path, history: Path | None) -> list[str]:
    flag = "--scenario" if args.kind == "bench" else "--spec"
    cmd = [args.binary, args.kind, "--quiet", flag, args.input, "--shard", f"{shard}/{args.shards}", "--out", str(out)]
    if args.models:
        cmd += ["--models", args.models]
    if history is not None:
        cmd += ["--history", str(history)]
    return cmd


@ray.remote
def run_shard(cmd: list[str], out: str, threads: int) -> dict:
    """Runs one shard unless its folder is complete; raises with the binary's stderr on failure."""
    if (Path(out) / "part.json").is_file():
        return {"out": out, "skipped": True, "wall_s": 0.0}
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    t0 = time.monotonic()
    r = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
    return {"out": out, "skipped": False, "wall_s": time.monotonic() - t0}


def rounds_of(args: argparse.Namespace) -> int:
    if args.kind == "bench":
        return 1
    with open(args.input, "rb") as f:
        search = tomllib.load(f).get("search", {})
    return int(search.get("rounds", 1)) if search.get("method") == "tpe" else 1


def run(args: argparse.Namespace) -> dict:
    run_dir = Path(args.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    history: Path | None = None
    summary: dict = {"rounds": [], "shards": args.shards}
    rounds = rounds_of(args)
    for rnd in range(rounds):
        stem = "" if rounds == 1 else f"round-{rnd}/"
        parts = [run_dir / f"{stem}parts/shard-{i}" for i in range(args.shards)]
        merged = run_dir / ("merged" if rnd == rounds - 1 else f"round-{rnd}/merged")
        for p in parts:
            p.parent.mkdir(parents=True, exist_ok=True)
        t_round = time.monotonic()
        if not ((merged / "report.json").is_file() or (merged / "sweep.json").is_file()):
            futures = [
                run_shard.options(num_cpus=args.cpus_per_shard).remote(
                    shard_command(args, i, p, history), str(p), args.cpus_per_shard
                )
                for i, p in enumerate(parts)
            ]
            done = ray.get(futures)
            t_merge = time.monotonic()
            r = subprocess.run(
                [args.binary, "merge", *map(str, parts), "--out", str(merged)],
                capture_output=True,
                text=True,
            )
            if r.returncode != 0:
                raise RuntimeError(f"merge of round {rnd} failed:\n{r.stderr}")
            summary["rounds"].append(
                {
                    "round": rnd,
                    "run": sum(not d["skipped"] for d in done),
                    "skipped": sum(d["skipped"] for d in done),
                    "shards_wall_s": round(t_merge - t_round, 3),
                    "merge_wall_s": round(time.monotonic() - t_merge, 3),
                }
            )
        else:
            summary["rounds"].append({"round": rnd, "skipped_merged": True})
        history = merged
    summary["merged"] = str(history)
    summary["wall_s"] = round(time.monotonic() - t0, 3)
    return summary


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """The driver's options (`main`'s command line)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--binary", default="microassist", help="the microassist binary (same path on every node)")
    ap.add_argument("--kind", choices=["bench", "sweep"], default="bench")
    ap.add_argument("--input", required=True, help="scenario file (bench) or sweep file (sweep)")
    ap.add_argument("--shards", type=int, required=True, help="N, the number of shards")
    ap.add_argument("--run-dir", required=True, help="shared folder for the parts and the merged result")
    ap.add_argument("--models", help="a models folder for every shard (default: each shard trains)")
    ap.add_argument("--cpus-per-shard", type=int, default=1, help="Ray CPUs (and rayon threads) per shard")
    ap.add_argument("--address", help="Ray cluster address (`auto` on a cluster node); default: a local Ray")
    ap.add_argument("--num-cpus", type=int, help="CPUs of the local Ray (only without --address)")
    args = ap.parse_args(argv)
    if args.shards < 1:
        ap.error("--shards must be ≥ 1")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.address:
        ray.init(address=args.address)
    else:
        ray.init(num_cpus=args.num_cpus, include_dashboard=False)
    try:
        print(json.dumps(run(args)))
    finally:
        ray.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
