"""A whole campaign: build the tasks, run the ones the store does not have, summarize, save the worst runs and
the plots.  ``offboard campaign`` is this function plus argument parsing and printing.

Campaign folder (default ``runs/campaigns/<scenario>-<key>``, the key a hash of what the draws and flights
depend on, so the same command resumes, and more runs or another controller extend the same folder)::

    campaign.json    the campaign as run last (spec, command)
    results.jsonl    one record per finished run (offboard/campaign/store.py)
    summary.json     what ``--json`` prints
    plots/*.png      one per metric (offboard/campaign/plots.py)
    worst/*.yaml     the worst runs of each controller, as scenarios (offboard/campaign/worst.py)
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

from offboard.campaign.build import base_mapping, campaign_key, controllers_of, make_tasks
from offboard.campaign.runner import execute, open_executor, scenario_of
from offboard.campaign.spec import CampaignSpec
from offboard.campaign.store import ResultStore
from offboard.campaign.summary import summarize
from offboard.campaign.worst import write_worst


def default_folder(spec: CampaignSpec, base: dict) -> Path:
    return Path("runs") / "campaigns" / f"{base.get('name')}-{campaign_key(spec, base)}"


def run_campaign(spec: CampaignSpec, *, out: str | Path | None = None, scheduler: str | None = None,
                 workers: int | None = None, max_runs: int | None = None, progress=None, plots: bool = True,
                 command: str | None = None, log=None) -> dict:
    """Run (or resume) ``spec``; the summary (see offboard/campaign/summary.py) with a ``campaign`` section.

    ``max_runs``: run at most that many new runs in this call (the campaign stays resumable); ``progress``: a
    callable ``(done, to_do)`` called after each run of this call; an exception from it interrupts the
    campaign like Ctrl-C.  KeyboardInterrupt goes on to the caller once the finished runs are stored.
    """
    log = log or (lambda *a: None)
    base = base_mapping(spec.scenario)
    tasks = make_tasks(spec, base)
    controllers = controllers_of(spec, base)
    folder = Path(out) if out is not None else default_folder(spec, base)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "campaign.json").write_text(json.dumps(
        {"spec": dataclasses.asdict(spec), "key": campaign_key(spec, base), "command": command,
         "tasks": len(tasks)}, indent=1, default=str))
    for c in controllers:  # a config problem must stop the campaign before it starts, not in a worker
        scenario_of(next(t for t in tasks if t["controller"] == c))
    store = ResultStore(folder)
    have = store.load()
    reused = sum(1 for t in tasks if t["id"] in have)
    todo = [t for t in tasks if t["id"] not in have]
    if max_runs is not None:
        todo = todo[:max_runs]
    executed = 0
    wall = 0.0
    desc = None
    if todo:
        ex = open_executor(scheduler, workers)
        desc = ex.description
        log(f"offboard campaign: {len(tasks)} runs ({spec.runs} x {', '.join(controllers)}), {reused} already in "
            f"{folder}, {len(todo)} to run on the {desc}")
        t0 = time.perf_counter()

        def on_record(rec):
            store.append(rec)
            have[rec["id"]] = rec

        try:
            executed = execute(todo, ex.executor, on_record, progress)
        finally:
            wall = time.perf_counter() - t0
            store.close()
            ex.close()
    records = [have[t["id"]] for t in tasks if t["id"] in have]
    summary = summarize(records, controllers)
    summary["campaign"] = {
        "scenario": spec.scenario, "runs": spec.runs, "seed": spec.seed, "controllers": list(controllers),
        "vary": [v.text for v in spec.variations], "missions": list(spec.missions), "disturbance": spec.disturbance,
        "duration_s": spec.duration_s, "px4_tune": spec.px4_tune, "folder": str(folder), "command": command,
        "tasks": len(tasks), "finished": len(records), "complete": len(records) == len(tasks),
        "executed": executed, "reused": reused, "executor": desc, "wall_time_s": wall,
        "runs_per_min": 60.0 * executed / wall if executed and wall > 0 else None,
    }
    by_id = {t["id"]: t for t in tasks}
    worst = write_worst(records, by_id, folder / "worst", spec.worst, controllers) if spec.worst else []
    for c in controllers:
        summary["controllers"][c]["worst"] = [w for w in worst if w["controller"] == c]
    if plots and records:
        from offboard.campaign.plots import campaign_plots

        summary["plots"] = campaign_plots(records, controllers, folder / "plots", str(base.get("name")))
    (folder / "summary.json").write_text(json.dumps(summary, indent=1, sort_keys=True))
    return summary


__all__ = ["run_campaign", "default_folder"]
