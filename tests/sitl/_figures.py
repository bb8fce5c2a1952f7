"""The tier's comparison figure: the ASMC and the autopilot's own position controller on the same plan.

Left: the horizontal path (reference, each flight) over the mission segment; right: |e| [m] over mission time.
Drawn from the run folders' controller.csv (offboard/report/load.read_log_csv).  Written next to the test's
results and, when $OFFBOARD_REAL_TIER_FIGURES names a folder (docs/figures for docs/real_autopilots.md), there.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np

from offboard.report.load import read_log_csv

#: the user_properties name under which a test leaves text for the run's terminal summary (tests/conftest.py's
#: pytest_terminal_summary prints it; under xdist the property travels from the worker with the report)
FIGURES_PROPERTY = "summary"


def _mission(run_dir: str, metrics: dict):
    log = read_log_csv(Path(run_dir) / "controller.csv")
    names = [s["segment"] for s in metrics["fly"]["plan"]]
    i = names.index("mission")
    seg = metrics["fly"]["plan"][i]
    sel = log["segment"] == i
    t = log["t_plan"][sel] - seg["start_s"]
    return t, log["p"][sel], log["p_ref"][sel], np.linalg.norm(log["e"][sel], axis=1)


def comparison_figure(title: str, flights: dict, out: Path) -> Path:
    """flights: label -> metrics (with ``_run_dir``); out: the PNG path.  Returns where it was written."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_xy, ax_e) = plt.subplots(1, 2, figsize=(12, 5))
    ref_drawn = False
    for label, m in flights.items():
        t, p, p_ref, e = _mission(m["_run_dir"], m)
        if not ref_drawn:
            ax_xy.plot(p_ref[:, 1] - p_ref[0, 1], p_ref[:, 0] - p_ref[0, 0], "k--", lw=1, label="reference")
            ref_drawn = True
        # each flight relative to its own reference start (each plan is anchored at its own arming point)
        ax_xy.plot(p[:, 1] - p_ref[0, 1], p[:, 0] - p_ref[0, 0], lw=1.3,
                   label=f"{label}: RMS last half {m['rmse_last_half_m']:.3f} m")
        ax_e.plot(t, e, lw=1.2, label=label)
    ax_xy.set_xlabel("east [m] (from the mission start)")
    ax_xy.set_ylabel("north [m]")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.legend(fontsize=8, loc="lower left")
    ax_e.axhline(0.05, color="r", lw=0.8, ls=":", label="0.05 m")
    ax_e.set_xlabel("mission time [s]")
    ax_e.set_ylabel("|e| [m]")
    ax_e.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    keep = os.environ.get("OFFBOARD_REAL_TIER_FIGURES")
    if keep:
        Path(keep).mkdir(parents=True, exist_ok=True)
        shutil.copy2(out, Path(keep) / out.name)
    return out
