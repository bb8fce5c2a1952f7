"""The report page: one self-contained HTML file (PNGs embedded as base64 data URIs, inline CSS, no script,
no external reference), so that it opens from disk without a server."""

from __future__ import annotations

import base64
import html
import math
from datetime import datetime
from pathlib import Path

from offboard.report.meta import KIND_LABELS

CSS = """
body { font-family: sans-serif; max-width: 1300px; margin: 1em auto; padding: 0 1em; color: #222; }
h1 { font-size: 1.4em; margin-bottom: 0.2em; }
.sub { color: #555; margin-top: 0; }
table { border-collapse: collapse; font-size: 0.9em; margin: 0.5em 0 1em 0; }
td, th { border: 1px solid #ccc; padding: 2px 8px; text-align: left; vertical-align: top; }
th { background: #f2f2f2; }
td.v { font-family: monospace; }
figure { margin: 1.5em 0; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: 0.9em; color: #333; max-width: 1100px; }
.skip { color: #805000; }
details { margin: 0.5em 0; }
pre { font-size: 0.8em; background: #f7f7f7; padding: 0.5em; overflow-x: auto; }
"""


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}" if math.isfinite(v) else str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_fmt(x) for x in v) + "]"
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    return str(v)


def flatten(d: dict, prefix: str = "") -> tuple[list[tuple[str, str]], list[tuple[str, list]]]:
    """Nested metrics -> ([(dotted key, value text)], [(dotted key, long list of text lines)])."""
    rows, lists = [], []
    for k in sorted(d):
        v, key = d[k], f"{prefix}{k}"
        if isinstance(v, dict):
            r, ls = flatten(v, key + ".")
            rows += r
            lists += ls
        elif isinstance(v, (list, tuple)) and v and any(isinstance(x, (str, dict)) for x in v):
            lists.append((key, [_fmt(x) for x in v]))
        else:
            rows.append((key, _fmt(v)))
    return rows, lists


def _table(rows, head=("quantity", "value")) -> str:
    body = "".join(f"<tr><td>{html.escape(k)}</td><td class='v'>{html.escape(v)}</td></tr>" for k, v in rows)
    return f"<table><tr><th>{head[0]}</th><th>{head[1]}</th></tr>{body}</table>"


def _reference_rows(meta: dict) -> list[tuple[str, str]]:
    rows = []
    for group in ("nominal", "bounds", "truth", "limits"):
        for k, v in (meta.get(group) or {}).items():
            rows.append((f"{group}.{k}", "none (not limited)" if group == "limits" and v is None else _fmt(v)))
    return rows


def _get(d: dict, path: str):
    for k in path.split("."):
        if not isinstance(d, dict) or k not in d:
            return None
        d = d[k]
    return d


SUMMARY = (  # (label, dotted key in the metrics, unit)
    ("outcome", "fly.outcome", ""),
    ("settling time (|e| <= 0.05 m)", "settling_time_s", "s"),
    ("max |e| after settling", "max_error_after_settle_m", "m"),
    ("RMS |e|, last half", "rmse_last_half_m", "m"),
    ("max |e| (whole log)", "max_error_m", "m"),
    ("max |e| whole flight", "fly.max_error_whole_flight_m", "m"),
    ("mass estimate (final)", "mass_estimate", "kg"),
    ("true mass", "true_mass_kg", "kg"),
    ("inertia estimate (final)", "inertia_estimate", "kg m²"),
    ("true inertia", "true_inertia_kg_m2", "kg m²"),
    ("thrust max / min", "thrust_n", "N"),
    ("time saturated (thrust / tilt / rate / torque)", "saturation_fraction", ""),
    ("state age p50 / p99 / max", "fly.loop.state_age_ms", "ms"),
    ("state-to-setpoint latency p50 / p99 / max", "fly.loop.state_to_setpoint_latency_ms", "ms"),
)


def summary_rows(m: dict) -> list[tuple[str, str]]:
    """The few numbers a reader looks at first, in words, from a metrics dict (what is there)."""
    rows = []
    for label, key, unit in SUMMARY:
        v = _get(m, key)
        if v is None:
            continue
        if key == "thrust_n":
            text = f"{_fmt(v.get('max'))} / {_fmt(v.get('min'))}"
        elif key == "saturation_fraction":
            text = " / ".join(f"{100 * v[k]:.1f} %" for k in ("thrust", "tilt", "rate", "torque") if k in v)
        elif isinstance(v, dict):
            text = " / ".join(_fmt(v.get(k)) for k in ("p50", "p99", "max"))
        else:
            text = _fmt(v)
        rows.append((label, f"{text} {unit}".strip()))
    return rows


def data_uri(png: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(Path(png).read_bytes()).decode("ascii")


def render_html(meta: dict, figures: list[dict], metrics: dict | None, metrics_note: str = "") -> str:
    """The page. figures: [{"title", "png" (path) , "caption"} or {"title", "skipped": reason}]."""
    e = html.escape
    title = meta.get("title", "flight report")
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{e(title)}</title>"
             f"<style>{CSS}</style></head><body>",
             f"<h1>{e(title)}</h1>",
             "<p class='sub'>" + " &middot; ".join(e(x) for x in (
                 "" if KIND_LABELS.get(meta.get("kind", ""), "?") in title else meta.get("kind", ""),
                 f"source: {meta['source']}" if meta.get("source") else "",
                 f"report written {datetime.now().strftime('%Y-%m-%d %H:%M:%S')}") if x) + "</p>"]
    parts.append("<h2>Metrics</h2>")
    if metrics:
        rows, lists = flatten(metrics)
        if metrics_note:
            parts.append(f"<p>{e(metrics_note)}</p>")
        parts.append(_table(summary_rows(metrics)))
        parts.append(f"<details><summary>all metrics ({len(rows)})</summary>{_table(rows)}</details>")
        for key, lines in lists:
            parts.append(f"<details><summary>{e(key)} ({len(lines)})</summary><pre>"
                         + e("\n".join(lines)) + "</pre></details>")
    else:
        parts.append("<p class='skip'>No metrics for this run.</p>")
    ref = _reference_rows(meta)
    parts.append("<h2>What the plots compare against</h2>")
    parts.append(_table(ref) if ref else "<p class='skip'>No bounds, limits or truth known for this run "
                 "(give the scenario with --config).</p>")
    parts.append("<h2>Figures</h2>")
    for i, f in enumerate(figures, 1):
        if "skipped" in f:
            parts.append(f"<h3>{i}. {e(f['title'])}</h3><p class='skip'>{e(f['skipped'])}</p>")
            continue
        parts.append(f"<figure><h3>{i}. {e(f['title'])}</h3><img alt='{e(f['title'])}' src='{data_uri(f['png'])}'>"
                     f"<figcaption>{e(f['caption'])} <i>({e(Path(f['png']).name)})</i></figcaption></figure>")
    parts.append("</body></html>")
    return "\n".join(parts)


__all__ = ["render_html", "flatten", "data_uri"]
