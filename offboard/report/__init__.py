"""``offboard report``: the flight report -- PNG figures and one self-contained HTML page.

    from offboard.report import write_report, load_run, meta_from_scenario
    log, meta = load_run("runs/20250101-120000")          # run folder, log CSV, .tlog/.ulg
    paths = write_report(log, meta, "runs/20250101-120000/report")   # {"html": ..., "pngs": [...]}

Modules: load (read a run back), meta (what the plots compare against: bounds, limits, truth, segments),
plots (one function per figure, matplotlib), html (the page), write (both), cli (the subcommand).
Importing this package does not import matplotlib.
"""

from offboard.report.load import load_run, read_log_csv
from offboard.report.meta import meta_from_scenario, setup_meta
from offboard.report.write import write_report

__all__ = ["write_report", "load_run", "meta_from_scenario", "read_log_csv", "setup_meta"]
