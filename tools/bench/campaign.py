#!/usr/bin/env python3
"""Campaign throughput: runs per minute on the local process pool against the number of workers, and the
overhead per run of the Dask distributed path, side by side on the same tasks.

    python tools/bench/campaign.py [--runs N] [--json]

The tasks are those of the issue-6 campaign (configs/paper_realistic.yaml, ASMC, mass and inertia +-40 %,
the paper's disturbance), N runs (default 60) per executor, each executor in a fresh campaign folder:

  local pool, 1 .. all cores          ``offboard campaign --workers K`` (spawned processes)
  Dask LocalCluster, all cores         a real scheduler and K single-threaded worker processes on loopback,
                                       reached through ``--scheduler tcp://...`` exactly as a remote cluster

Per executor: wall time of the whole campaign (start-up included), runs/min, and the mean wall time of one
run inside its worker.  The Dask overhead per run is (Dask wall - local wall at the same worker count) / N;
the results of every executor are checked to be identical (the metrics are a function of the task only).
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def spec(runs: int):
    from offboard.campaign.spec import CampaignSpec, parse_vary

    s = CampaignSpec(str(ROOT / "configs/paper_realistic.yaml"), runs=runs, controllers=("asmc",),
                     disturbance="paper", worst=0)
    for v in ("mass_kg=-40%..+40%", "inertia_kg_m2=-40%..+40%"):
        s = s.with_variation(parse_vary(v))
    return s


def one(runs: int, folder: Path, *, workers=None, scheduler=None) -> dict:
    from offboard.campaign.campaign import run_campaign

    t0 = time.perf_counter()
    s = run_campaign(spec(runs), out=folder, workers=workers, scheduler=scheduler, plots=False, log=lambda *a: None)
    wall = time.perf_counter() - t0
    rec = [json.loads(x) for x in (folder / "results.jsonl").read_text().splitlines() if x.strip()]
    return {"executor": s["campaign"]["executor"], "wall_s": wall, "runs_per_min": 60.0 * runs / wall,
            "mean_run_s": sum(r["wall_time_s"] for r in rec) / len(rec),
            "metrics": sorted((r["id"], json.dumps(r["metrics"], sort_keys=True)) for r in rec)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=60)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    from offboard.campaign.runner import default_workers

    cores = default_workers()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for k in range(1, cores + 1):
            rows.append({"workers": k, **one(args.runs, tmp / f"local{k}", workers=k)})
        from distributed import LocalCluster

        with LocalCluster(n_workers=cores, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster:
            rows.append({"workers": cores, **one(args.runs, tmp / "dask", scheduler=cluster.scheduler_address)})
    base = rows[0]
    identical = all(r["metrics"] == base["metrics"] for r in rows)
    local_same = next(r for r in rows[:-1] if r["workers"] == cores)
    dask = rows[-1]
    out = {
        "machine": f"{platform.machine()}, {cores} cores, Python {platform.python_version()}",
        "runs_per_executor": args.runs,
        "results_identical": identical,
        "executors": [{k: v for k, v in r.items() if k != "metrics"} | {"speedup_vs_1_worker":
                                                                         r["runs_per_min"] / base["runs_per_min"]}
                      for r in rows],
        "dask_overhead_per_run_s": (dask["wall_s"] - local_same["wall_s"]) / args.runs,
        "dask_vs_local_wall_ratio": dask["wall_s"] / local_same["wall_s"],
    }
    if args.json:
        print(json.dumps(out, indent=1))
        return 0
    print(f"{out['machine']}; {args.runs} runs per executor; results identical on all: {identical}")
    print(f"| executor | workers | wall [s] | runs/min | speed-up vs 1 worker | mean run in worker [s] |")
    print("|---|---|---|---|---|---|")
    for r in out["executors"]:
        print(f"| {r['executor']} | {r['workers']} | {r['wall_s']:.1f} | {r['runs_per_min']:.0f} | "
              f"{r['speedup_vs_1_worker']:.2f} | {r['mean_run_s']:.3f} |")
    print(f"Dask overhead per run: {1e3 * out['dask_overhead_per_run_s']:.0f} ms "
          f"(Dask / local wall at {cores} workers: {out['dask_vs_local_wall_ratio']:.2f})")
    return 0 if identical else 1


if __name__ == "__main__":
    sys.exit(main())
