"""Campaign plots (matplotlib, no display), one PNG per metric: the empirical distribution over the runs of
each controller (the curve stops at the fraction of runs that have the metric: the rest failed), and the
max error after settling against each drawn quantity (failed runs drawn as crosses on the top edge).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from offboard.campaign.summary import METRICS, SATURATIONS, run_values, succeeded


def _ecdf(ax, xs, n, label, color):
    a = np.sort(np.asarray([x for x in xs if math.isfinite(x)], dtype=float))
    if n == 0:
        return
    y = np.arange(1, len(a) + 1) / n
    ax.step(np.concatenate([[a[0] if len(a) else 0.0], a]), np.concatenate([[0.0], y]), where="post",
            label=f"{label} ({100 * len(a) / n:.1f} % of runs)", color=color, lw=1.4)


def _scalar(v):
    if isinstance(v, list):
        return float(np.mean(v))
    return float(v) if isinstance(v, (int, float)) else None


def _save(plt, fig, path: Path, files: list) -> None:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    files.append(str(path))


def campaign_plots(records: list[dict], controllers: tuple[str, ...], folder: Path, title: str) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    colors = {c: f"C{i}" for i, c in enumerate(controllers)}
    by = {c: [r for r in records if r["controller"] == c] for c in controllers}
    files = []
    for name, (label, unit) in METRICS.items():
        fig, ax = plt.subplots(figsize=(7, 4.2))
        for c in controllers:
            _ecdf(ax, [run_values(r["metrics"])[name] for r in by[c]], len(by[c]), c, colors[c])
        if name.endswith("_m") or name.endswith("_kg") or name.endswith("_pct"):
            ax.set_xscale("log")
        if name == "max_error_after_settle_m":
            ax.axvline(0.1, color="r", ls=":", lw=1, label="0.1 m")
        ax.axhline(0.95, color="0.6", ls="--", lw=0.8)
        ax.set_xlabel(f"{label} [{unit}]")
        ax.set_ylabel("fraction of runs")
        ax.set_ylim(0, 1.02)
        ax.set_title(f"{title}: {label}", fontsize=10)
        ax.legend(fontsize=8, loc="lower right")
        ax.grid(True, which="both", alpha=0.3)
        _save(plt, fig, folder / f"{name}.png", files)
    fig, axs = plt.subplots(2, 2, figsize=(9, 6), sharey=True)
    for ax, kind in zip(axs.ravel(), SATURATIONS):
        for c in controllers:
            _ecdf(ax, [100.0 * r["metrics"]["saturation_fraction"][kind] for r in by[c]], len(by[c]), c, colors[c])
        ax.set_xlabel(f"time at the {kind} limit [%]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    axs[0, 0].set_ylabel("fraction of runs")
    axs[1, 0].set_ylabel("fraction of runs")
    fig.suptitle(f"{title}: saturation time", fontsize=10)
    _save(plt, fig, folder / "saturation_time_pct.png", files)
    drawn = sorted({k for r in records for k, v in r["draw"].items() if _scalar(v) is not None})
    if drawn:
        fig, axs = plt.subplots(1, len(drawn), figsize=(4.5 * len(drawn), 4), squeeze=False, sharey=True)
        for ax, k in zip(axs[0], drawn):
            for c in controllers:
                ok = [r for r in by[c] if succeeded(r["metrics"])]
                bad = [r for r in by[c] if not succeeded(r["metrics"])]
                ax.scatter([_scalar(r["draw"][k]) for r in ok],
                           [r["metrics"]["max_error_after_settle_m"] for r in ok], s=6, alpha=0.5,
                           color=colors[c], label=c)
                if bad:
                    ax.scatter([_scalar(r["draw"][k]) for r in bad], [1.0] * len(bad), marker="x", s=18,
                               color=colors[c], label=f"{c}: failed ({len(bad)})")
            ax.set_yscale("log")
            ax.axhline(0.1, color="r", ls=":", lw=1)
            ax.set_xlabel(k + (" (mean of the elements)" if any(isinstance(r["draw"].get(k), list)
                                                                  for r in records) else ""))
            ax.grid(True, which="both", alpha=0.3)
        axs[0, 0].set_ylabel("max |e| after settling [m] (failed: 1 m)")
        axs[0, 0].legend(fontsize=7)
        fig.suptitle(f"{title}: max error after settling against the draws", fontsize=10)
        _save(plt, fig, folder / "max_error_vs_draws.png", files)
    return files


__all__ = ["campaign_plots"]
