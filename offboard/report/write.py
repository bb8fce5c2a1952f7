"""``write_report(log, meta, out_dir)``: every figure of offboard/report/plots.py as a PNG plus report.html."""

from __future__ import annotations

from pathlib import Path

import numpy as np

DPI = 100


def log_metrics(log: dict) -> dict:
    """The tracking metrics of the whole log (offboard/metrics.py), for a log that came without its own."""
    from offboard.metrics import tracking_metrics

    t = log["t"] - log["t"][0]
    dt = float(t[1] - t[0]) if len(t) > 1 else 0.0
    err = np.linalg.norm(log["e"], axis=1)
    torque = log.get("torque_nm", np.full((len(t), 3), np.nan))
    m = tracking_metrics(t, err, log["thrust_n"], torque, float(t[-1]) + dt)
    m["max_error_m"] = float(np.max(err))
    m["mass_estimate"] = float(log["m_hat"][-1])
    m["inertia_estimate"] = [float(x) for x in log["I_hat"][-1]]
    if "d_hat" in log:
        m["force_estimate_n"] = [float(x) for x in log["d_hat"][-1]]
        m["drag_estimate_n_s_m"] = [float(x) for x in log["drag_hat"][-1]]
    if "flags" in log:
        m["saturation_fraction"] = {k: float(np.mean(log["flags"][:, i] > 0.5))
                                    for i, k in enumerate(("thrust", "tilt", "rate", "torque"))}
    m["duration_s"] = float(t[-1]) + dt
    return m


def write_report(log: dict, meta: dict, out_dir) -> dict:
    """Write the figures (PNG) and ``report.html`` into ``out_dir`` (created); ``{"html": path, "pngs": [..]}``.

    ``log``: the per-step dict of arrays of ``offboard sim`` / ``offboard fly`` / the replay; ``meta``: see
    offboard/report/meta.py.  A figure whose data is not in the log is left out and the page says why.
    """
    import matplotlib

    matplotlib.use("Agg")
    from offboard.report.html import render_html
    from offboard.report.plots import FIGURES, Skip, TimeAxis

    if not len(log.get("t", ())):
        raise ValueError("empty log: nothing to report")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    meta = dict(meta)
    meta.setdefault("title", "flight report")
    note = ""
    if not meta.get("metrics") and all(k in log for k in ("e", "thrust_n", "m_hat", "I_hat")):
        meta["metrics"], note = log_metrics(log), "Computed from the log over its whole length (offboard/metrics.py)."
    ta = TimeAxis.of(log, meta)
    figures, pngs = [], []
    for name, title, make in FIGURES:
        try:
            fig, caption = make(log, meta, ta)
        except Skip as why:
            figures.append({"title": title, "skipped": str(why)})
            continue
        png = out / f"{name}.png"
        fig.savefig(png, dpi=DPI)
        pngs.append(str(png))
        figures.append({"title": title, "png": png, "caption": caption})
    page = out / "report.html"
    page.write_text(render_html(meta, figures, meta.get("metrics"), note), encoding="utf-8")
    return {"html": str(page), "pngs": pngs}


__all__ = ["write_report", "log_metrics"]
