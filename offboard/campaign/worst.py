"""The worst runs of each controller as complete scenario files: ``offboard sim --config FILE`` flies them
again bit for bit (the task's mapping is the scenario; the seed, draws and controller are in it).

Worst first: a divergence or a non-finite command, then a ground impact, then never settled, then the largest
max error after settling (among failures, the largest RMS error); ties by run index.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import yaml

from offboard.campaign.summary import failure_kind, run_values

SEVERITY = {None: 0, "not settled": 1, "ground impact": 2, "diverged": 3, "non-finite command": 3, "failed": 3}


def rank_key(rec: dict):
    m = rec["metrics"]
    v = run_values(m)
    e = v["max_error_after_settle_m"]
    if not math.isfinite(e):
        e = v["rmse_last_half_m"] if math.isfinite(v["rmse_last_half_m"]) else 0.0
    return (-SEVERITY[failure_kind(m)], -e, rec["index"])


def _shown(path: Path) -> str:
    """Relative to the working directory when below it, else absolute."""
    try:
        rel = os.path.relpath(path)
    except ValueError:
        return str(path)
    return str(Path(path).resolve()) if rel.startswith("..") else rel


def sim_command(path: Path, task: dict) -> str:
    cmd = f"offboard sim --config {_shown(path)}"
    if task.get("mission"):
        cmd += f" --mission {task['mission']}"
        if task.get("duration_s") is not None:
            cmd += f" --duration {task['duration_s']!r}"
    return cmd


def outcome(m: dict) -> str:
    k = failure_kind(m)
    if k is None:
        return f"max |e| after settling {m['max_error_after_settle_m']:.4f} m, settled at {m['settling_time_s']:.2f} s"
    return m["failure"] if m.get("failure") else k


def write_worst(records: list[dict], tasks: dict[str, dict], folder: Path, k: int,
                controllers: tuple[str, ...]) -> list[dict]:
    """The ``k`` worst runs per controller as ``folder/<controller>-<rank>-run<index>.yaml``; old files there go."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    for old in folder.glob("*.yaml"):
        old.unlink()
    out = []
    for c in controllers:
        mine = sorted((r for r in records if r["controller"] == c), key=rank_key)[:k]
        for rank, rec in enumerate(mine, 1):
            task = tasks[rec["id"]]
            path = folder / f"{c}-{rank}-run{rec['index']:04d}.yaml"
            drawn = ", ".join(f"{n}={_g(v)}" for n, v in rec["draw"].items()) or "nothing drawn"
            header = [f"worst run {rank} of {c} in the campaign: {outcome(rec['metrics'])}",
                      f"run {rec['index']}, task {rec['id']}: {drawn}",
                      f"reproduce: {sim_command(path, task)}"]
            text = "".join(f"# {h}\n" for h in header)
            text += yaml.safe_dump(task["scenario"], sort_keys=False, default_flow_style=None, width=120)
            path.write_text(text)
            out.append({"controller": c, "rank": rank, "index": rec["index"], "id": rec["id"], "path": str(path),
                        "command": sim_command(path, task), "outcome": outcome(rec["metrics"])})
    return out


def _g(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(f"{x:.4g}" for x in v) + "]"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


__all__ = ["write_worst", "rank_key", "sim_command"]
