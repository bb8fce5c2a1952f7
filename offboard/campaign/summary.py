"""Campaign statistics per controller, and the paired comparison between controllers.

A run *succeeds* when it neither diverged nor hit the ground and settled (|e| <= 0.05 m to the end) at least
1 s before the end, so that its max error after settling exists (offboard/metrics.py).  Percentiles are taken
over ALL runs of a controller, a run without the metric (never settled, failed) counting as +infinity: the
95th percentile of the max error after settling is the error that 95 % of the runs stay within, so it is
finite only if at least 95 % of the runs succeeded (null in JSON otherwise).  A percentile is a value of one of
the runs (numpy's ``inverted_cdf``), not an interpolation.
"""

from __future__ import annotations

import math

import numpy as np

PCTS = (50, 90, 95, 99)
SATURATIONS = ("thrust", "tilt", "rate", "torque")
INF = math.inf


def succeeded(m: dict) -> bool:
    return bool(m["ok"]) and m.get("max_error_after_settle_m") is not None


def failure_kind(m: dict) -> str | None:
    """None (success), 'ground impact', 'diverged', 'non-finite command' or 'not settled'."""
    if succeeded(m):
        return None
    if m["ok"]:
        return "not settled"
    f = m.get("failure") or ""
    for kind in ("ground impact", "diverged", "non-finite command"):
        if kind in f:
            return kind
    return "failed"


def _num(x) -> float:
    if x is None:
        return INF
    x = float(x)
    return x if math.isfinite(x) else INF


def run_values(m: dict) -> dict:
    """The per-run numbers the statistics are made of (+inf: the run has none)."""
    ok = succeeded(m)
    mh, mt = m.get("mass_estimate"), m.get("true_mass_kg")
    ih, it = m.get("inertia_estimate"), m.get("true_inertia_kg_m2")
    mass_err = abs(_num(mh) - mt) if mh is not None and math.isfinite(_num(mh)) else INF
    if ih is not None and all(math.isfinite(_num(a)) for a in ih):
        inertia_err = max(100.0 * abs(float(a) - b) / b for a, b in zip(ih, it))
    else:
        inertia_err = INF
    return {
        "settling_time_s": _num(m.get("settling_time_s")) if m["ok"] else INF,
        "max_error_after_settle_m": _num(m.get("max_error_after_settle_m")) if ok else INF,
        "rmse_last_half_m": _num(m.get("rmse_last_half_m")) if m["ok"] else INF,
        "mass_estimate_error_kg": mass_err,
        "inertia_estimate_error_pct": inertia_err,
    }


METRICS = {  # name -> (label, unit) for tables and plots
    "settling_time_s": ("settling time", "s"),
    "max_error_after_settle_m": ("max |e| after settling", "m"),
    "rmse_last_half_m": ("RMS |e|, last half", "m"),
    "mass_estimate_error_kg": ("|m_hat - m| at the end", "kg"),
    "inertia_estimate_error_pct": ("max |I_hat - I| / I at the end", "%"),
}


def percentiles(xs) -> dict:
    a = np.asarray(xs, dtype=float)
    if a.size == 0:
        return {f"p{p}": None for p in PCTS} | {"max": None}
    out = {f"p{p}": float(np.percentile(a, p, method="inverted_cdf")) for p in PCTS}
    out["max"] = float(a.max())
    return {k: (v if math.isfinite(v) else None) for k, v in out.items()}


def controller_summary(records: list[dict]) -> dict:
    n = len(records)
    ms = [r["metrics"] for r in records]
    vals = [run_values(m) for m in ms]
    kinds: dict[str, int] = {}
    for m in ms:
        k = failure_kind(m)
        if k is not None:
            kinds[k] = kinds.get(k, 0) + 1
    succ = sum(1 for m in ms if succeeded(m))
    out = {"runs": n, "successes": succ, "success_rate": succ / n if n else None, "failures": kinds}
    for name in METRICS:
        out[name] = percentiles([v[name] for v in vals])
    sat = {}
    for kind in SATURATIONS:
        xs = np.array([100.0 * float(m["saturation_fraction"][kind]) for m in ms]) if n else np.zeros(0)
        sat[kind] = {"mean": float(xs.mean()) if n else None,
                     "p95": float(np.percentile(xs, 95, method="inverted_cdf")) if n else None}
    out["saturation_time_pct"] = sat
    for name in ("settling_time_s", "max_error_after_settle_m", "rmse_last_half_m"):
        out[f"p95_{name}"] = out[name]["p95"]
    wall = [float(r.get("wall_time_s") or 0.0) for r in records]
    out["mean_run_wall_time_s"] = float(np.mean(wall)) if wall else None
    return out


def paired(by_ctl: dict[str, dict[int, dict]], first: str) -> dict:
    """``first`` against each other controller on the runs both flew (the same draws and seeds)."""
    out = {}
    a = by_ctl.get(first, {})
    for other, b in by_ctl.items():
        if other == first:
            continue
        idx = sorted(set(a) & set(b))
        both = only_a = only_b = neither = lower = 0
        for i in idx:
            sa, sb = succeeded(a[i]["metrics"]), succeeded(b[i]["metrics"])
            both += sa and sb
            only_a += sa and not sb
            only_b += sb and not sa
            neither += not sa and not sb
            ea = run_values(a[i]["metrics"])["max_error_after_settle_m"]
            eb = run_values(b[i]["metrics"])["max_error_after_settle_m"]
            lower += ea < eb
        out[f"{first}_vs_{other}"] = {
            "runs": len(idx), "both_succeed": both, f"only_{first}": only_a, f"only_{other}": only_b,
            "neither": neither, f"{first}_lower_max_error_after_settle": lower}
    return out


def summarize(records: list[dict], controllers: tuple[str, ...]) -> dict:
    by_ctl: dict[str, dict[int, dict]] = {c: {} for c in controllers}
    for r in records:
        if r["controller"] in by_ctl:
            by_ctl[r["controller"]][r["index"]] = r
    return {"controllers": {c: controller_summary(list(by_ctl[c].values())) for c in controllers},
            "paired": paired(by_ctl, controllers[0]) if len(controllers) > 1 else {}}


def _f(x, nd=3) -> str:
    return "-" if x is None else f"{x:.{nd}f}"


def format_table(summary: dict) -> str:
    """The per-controller table printed by ``offboard campaign`` (and pasted in docs/campaign.md)."""
    rows = [("controller", "runs", "success", "settling p50 / p95 [s]", "max|e| after settle p50 / p95 / max [m]",
             "RMSE p95 [m]", "|m̂-m| p95 [kg]", "rate sat. mean [%]", "failures")]
    for c, s in summary["controllers"].items():
        fails = ", ".join(f"{k} {v}" for k, v in sorted(s["failures"].items())) or "none"
        e = s["max_error_after_settle_m"]
        rows.append((c, str(s["runs"]), f"{100 * s['success_rate']:.1f} %" if s["runs"] else "-",
                     f"{_f(s['settling_time_s']['p50'], 2)} / {_f(s['settling_time_s']['p95'], 2)}",
                     f"{_f(e['p50'], 4)} / {_f(e['p95'], 4)} / {_f(e['max'], 4)}",
                     _f(s["rmse_last_half_m"]["p95"], 4), _f(s["mass_estimate_error_kg"]["p95"], 3),
                     _f(s["saturation_time_pct"]["rate"]["mean"], 1), fails))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["| " + " | ".join(r[i].ljust(w[i]) for i in range(len(r))) + " |" for r in rows]
    lines.insert(1, "|" + "|".join("-" * (x + 2) for x in w) + "|")
    return "\n".join(lines)


__all__ = ["summarize", "controller_summary", "paired", "succeeded", "failure_kind", "run_values", "percentiles",
           "format_table", "METRICS", "SATURATIONS"]
