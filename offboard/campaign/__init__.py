"""Robustness campaigns: N seeded runs of the in-process simulator over uncertainty and faults.

    spec.py      the --vary grammar and the campaign YAML (names with units, errors naming the field)
    sampling.py  per-run draws from (campaign seed, run index, variable name): any run is reproducible alone,
                 and every controller sees the same draws (paired comparison)
    build.py     a draw applied to the scenario (as a plain YAML mapping, so that a run is a self-contained task)
    runner.py    run_one(task) -> record, on a local process pool or a Dask distributed cluster
    store.py     results appended per finished run (JSONL): an interrupted campaign resumes
    summary.py   success rate, percentiles, paired comparison
    plots.py     one PNG per metric
    worst.py     the worst runs as scenario files that `offboard sim --config` reproduces exactly
    cli.py       `offboard campaign`

See docs/campaign.md.  Importing this package imports nothing heavy (the CLI registers itself cheaply).
"""
