"""The report's figures, one function each: ``(log, meta, ax_time) -> (Figure, caption)`` or :class:`Skip`.

Units SI, world frame NED (altitude is drawn as -down), body frame FRD, quaternions [x, y, z, w].  Every
figure uses ``matplotlib.figure.Figure`` directly (no pyplot, no display, no global state); matplotlib is
imported here only, and this module is imported only when a report is written.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from matplotlib.figure import Figure

SETTLE_BAND_M = 0.05  # the settling band of offboard.metrics
WORLD_AXES = ("x (north)", "y (east)", "z (down)")
BODY_AXES = ("x (roll)", "y (pitch)", "z (yaw)")
LIMIT_STYLE = {"color": "tab:red", "ls": "--", "lw": 1.0}
TRUTH_STYLE = {"color": "k", "ls": "-.", "lw": 1.2}
SAT_COLOR = "tab:red"


class Skip(Exception):
    """A figure that does not apply to this log; the message says why (shown in the HTML)."""


@dataclass
class TimeAxis:
    """The x axis shared by the time plots: plan time for a flight flown on one plan, else log time [s]."""

    t: np.ndarray
    label: str
    segments: list  # [{"segment", "start_s"}] in the units of t, or []

    @staticmethod
    def of(log: dict, meta: dict) -> "TimeAxis":
        tp = log.get("t_plan")
        one_plan = "plan" not in log or len(np.unique(log["plan"][np.isfinite(log["plan"])])) <= 1
        if tp is not None and len(tp) and np.all(np.isfinite(tp)) and one_plan:
            return TimeAxis(tp, "plan time [s]", list(meta.get("segments") or []))
        return TimeAxis(log["t"], "time [s]", [])

    def mark_segments(self, axs, names_on=0) -> None:
        """Thin vertical lines at the plan's segment starts; the names on ``axs[names_on]``."""
        for ax in axs:
            for s in self.segments:
                ax.axvline(s["start_s"], color="0.75", lw=0.8, zorder=0)
        if self.segments:
            ax = axs[names_on]
            for s in self.segments:
                ax.text(s["start_s"], 0.97, " " + s["segment"], transform=ax.get_xaxis_transform(), fontsize=7,
                        va="top", ha="left", rotation=90, color="0.35")


def _fig(title: str, sub: str, **kw) -> Figure:
    fig = Figure(**kw)
    fig.suptitle(f"{title}\n{sub}", fontsize=10)
    return fig


def _finish(fig: Figure) -> Figure:
    fig.set_layout_engine("constrained")
    return fig


def _need(log: dict, *keys: str) -> None:
    missing = [k for k in keys if k not in log]
    if missing:
        raise Skip(f"not in this log: {', '.join(missing)}")


def _sat_spans(ax, t, flag, label: str) -> None:
    """Shade where a saturation flag is set (one legend entry)."""
    on = np.asarray(flag) > 0.5
    if on.any():
        ax.fill_between(t, 0, 1, where=on, step="mid", transform=ax.get_xaxis_transform(), color=SAT_COLOR,
                        alpha=0.15, lw=0, label=f"{label} limit active")


def _legend_right(ax) -> None:
    """The legend outside the axes on the right: it never hides a curve or a limit."""
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)


def _legend_below(fig, axs) -> None:
    """One legend for the whole figure under the axes (the same entries in every panel)."""
    seen = {}
    for ax in np.ravel(axs):
        for h, lab in zip(*ax.get_legend_handles_labels()):
            seen.setdefault(lab, h)
    fig.legend(list(seen.values()), list(seen), loc="outside lower center", ncol=min(len(seen), 6), fontsize=8)


def _num(x) -> str:
    return "none" if x is None else f"{x:g}"


def _limit_lines(ax, lo, hi, label: str) -> None:
    drawn = False
    for v in (lo, hi):
        if v is not None and np.isfinite(v):
            ax.axhline(v, label=None if drawn else label, **LIMIT_STYLE)
            drawn = True


def _zoom_ylim(ax, y: np.ndarray, floor: float) -> None:
    """Fit the y axis to ``y`` (the part of the run after the transient) and 0, at least ``floor`` each way."""
    y = y[np.isfinite(y)]
    lo, hi = (min(float(y.min()), 0.0), max(float(y.max()), 0.0)) if len(y) else (0.0, 0.0)
    lo, hi = min(lo, -floor), max(hi, floor)
    pad = 0.1 * (hi - lo)
    ax.set_ylim(lo - pad, hi + pad)


def _clip_transient(ax, t, y, late, unit: str, limit=None) -> bool:
    """When a start-up spike would flatten the rest, fit the y axis to the run after the transient (and the
    limit) and say where the spike went; True if clipped."""
    y = np.asarray(y, dtype=float)
    if late.sum() < 2 or not np.isfinite(y).any():
        return False
    top = 1.3 * float(np.nanmax(np.abs(y[late])))
    if limit is not None:
        top = max(top, 1.1 * limit)
    k = int(np.nanargmax(np.abs(y)))
    if not abs(y[k]) > 3 * top or top == 0:
        return False
    ax.set_ylim(-top, top)
    ax.text(0.99, 0.97, f"off scale: |peak| {abs(y[k]):.3g} {unit} at {t[k]:.2f} s", transform=ax.transAxes,
            fontsize=8, ha="right", va="top", color="0.25",
            bbox={"facecolor": "white", "edgecolor": "0.8", "alpha": 0.9})
    return True


def _after_transient(t: np.ndarray, err: np.ndarray) -> float:
    """The time [s] from which the zoomed panels are drawn: the settling time when the run leaves the 0.05 m
    band and settles within its first three quarters, else the start of its second quarter."""
    from offboard.metrics import settling_time

    ts = settling_time(t, err, SETTLE_BAND_M)
    span = t[-1] - t[0]
    return ts if ts is not None and t[0] < ts <= t[0] + 0.75 * span else t[0] + 0.25 * span


# ----------------------------------------------------------------------------------------------- the figures


def path_figure(log, meta, ta):
    _need(log, "p", "p_ref")
    p, r = log["p"], log["p_ref"]
    fig = _fig(meta["title"], "path against the reference (NED drawn as east, north, altitude = -down)",
               figsize=(12, 5.5))
    ax = fig.add_subplot(1, 2, 1, projection="3d")
    ax.plot(p[:, 1], p[:, 0], -p[:, 2], color="C0", lw=2.2, alpha=0.6, label="vehicle")
    ax.plot(r[:, 1], r[:, 0], -r[:, 2], "k--", lw=0.9, label="reference")
    ax.scatter([p[0, 1]], [p[0, 0]], [-p[0, 2]], color="C2", s=25, label="start")
    ax.scatter([p[-1, 1]], [p[-1, 0]], [-p[-1, 2]], color="C3", marker="s", s=25, label="end")
    ax.set_xlabel("east [m]")
    ax.set_ylabel("north [m]")
    ax.set_zlabel("altitude = -down [m]")
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title("3-D", fontsize=9)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.plot(p[:, 1], p[:, 0], color="C0", lw=2.2, alpha=0.6, label="vehicle")
    ax2.plot(r[:, 1], r[:, 0], "k--", lw=0.9, label="reference")
    ax2.plot(p[0, 1], p[0, 0], "o", color="C2", label="start")
    ax2.plot(p[-1, 1], p[-1, 0], "s", color="C3", label="end")
    ax2.set_xlabel("east [m]")
    ax2.set_ylabel("north [m]")
    ax2.set_aspect("equal", adjustable="datalim")
    ax2.grid(alpha=0.3)
    ax2.legend(fontsize=8)
    ax2.set_title("top view (north up)", fontsize=9)
    return _finish(fig), ("The flown path (true position) against the reference. 3-D on the left with altitude "
                          "= -down (NED), the map view on the right with north up.")


def _metrics_note(meta) -> str:
    m = meta.get("metrics") or {}
    parts = []
    if "settling_time_s" in m:
        ts = m["settling_time_s"]
        parts.append("settling time " + ("never" if ts is None else f"{ts:.2f} s"))
    if m.get("max_error_after_settle_m") is not None:
        parts.append(f"max |e| after settling {m['max_error_after_settle_m']:.4f} m")
    if m.get("rmse_last_half_m") is not None:
        parts.append(f"RMS |e| last half {m['rmse_last_half_m']:.4f} m")
    if parts and meta.get("kind") == "fly":
        parts.append("(mission segment)")
    return ", ".join(parts)


def _zoom_useful(y: np.ndarray, late: np.ndarray) -> bool:
    """Whether a zoom on ``y[late]`` shows more than the whole run does (its range is under half)."""
    whole = np.nanmax(np.abs(y)) if np.isfinite(y).any() else 0.0
    return bool(late.sum() > 1 and whole > 0 and np.nanmax(np.abs(y[late])) < 0.5 * whole)


def _axis_lines(ax, t, y, key, names, sel=None) -> None:
    sel = slice(None) if sel is None else sel
    for i, name in enumerate(names):
        ax.plot(t[sel], y[sel, i], lw=1, label=f"{key} {name}")


def error_figure(log, meta, ta):
    _need(log, "e")
    t, e = ta.t, log["e"]
    err = np.linalg.norm(e, axis=1)
    t0 = _after_transient(t, err)
    late = t >= t0
    zoom = _zoom_useful(e, late)
    fig = _fig(meta["title"], "position error e = p - p_ref", figsize=(12, 9 if zoom else 6.5))
    axs = fig.subplots(3 if zoom else 2, 1)
    axs[1].sharex(axs[0])
    pos = np.maximum(err, 1e-6)
    axs[0].semilogy(t, pos, color="C0", lw=1, label="|e|")
    axs[0].axhline(SETTLE_BAND_M, color="tab:green", ls=":", lw=1.5, label=f"settling band {SETTLE_BAND_M} m")
    axs[0].set_ylim(max(1e-4, 0.5 * float(np.nanmin(pos))), 3 * max(SETTLE_BAND_M, float(np.nanmax(pos))))
    axs[0].set_ylabel("|e| [m] (log scale)")
    note = _metrics_note(meta)
    if note:
        axs[0].set_title(note, fontsize=9, loc="left")
    _axis_lines(axs[1], t, e, "e", WORLD_AXES)
    axs[1].set_ylabel("e [m], whole run")
    cap = ("Position error e = p - p_ref [m] (NED). Top: |e| on a log scale against the 0.05 m settling band. "
           "Below: each axis over the whole run")
    if zoom:
        _axis_lines(axs[2], t, e, "e", WORLD_AXES, late)
        _zoom_ylim(axs[2], e[late].ravel(), 0.005)
        lo, hi = axs[2].get_ylim()
        for k, v in enumerate(b for b in (-SETTLE_BAND_M, SETTLE_BAND_M) if lo < b < hi):
            axs[2].axhline(v, color="tab:green", ls=":", lw=1.5, label=None if k else f"±{SETTLE_BAND_M} m band")
        axs[2].set_xlim(t[late][0], t[-1])
        axs[2].set_ylabel(f"e [m], zoom from {t0:.1f} s")
        cap += f", and zoomed to the part after the initial transient (from {t0:.1f} s)"
    for ax in axs:
        ax.grid(alpha=0.3)
        _legend_right(ax)
    for ax in axs[1:]:
        ax.set_xlabel(ta.label)
    ta.mark_segments(axs)
    return _finish(fig), cap + "."


def sliding_figure(log, meta, ta):
    _need(log, "S", "X")
    t = ta.t
    t0 = _after_transient(t, np.linalg.norm(log["e"], axis=1)) if "e" in log else t[0]
    late = t >= t0
    rows = (("S", "m/s", WORLD_AXES, "position"), ("X", "rad/s", BODY_AXES, "attitude"))
    zoom = any(_zoom_useful(log[key], late) for key, *_ in rows)
    fig = _fig(meta["title"], "sliding variables", figsize=(12, 7) if zoom else (11, 7))
    axs = fig.subplots(2, 2 if zoom else 1, sharex="col", squeeze=False)
    for row, (key, unit, names, what) in enumerate(rows):
        y = log[key]
        _axis_lines(axs[row, 0], t, y, key, names)
        axs[row, 0].set_ylabel(f"{key} ({what}) [{unit}]")
        axs[row, 0].legend(fontsize=8, ncol=3, loc="upper right")
        if zoom:
            _axis_lines(axs[row, 1], t, y, key, names, late)
            axs[row, 1].set_ylabel(f"{key} [{unit}], from {t0:.1f} s")
            _zoom_ylim(axs[row, 1], y[late].ravel(), 1e-3)
    if zoom:
        axs[0, 0].set_title("whole run", fontsize=9)
        axs[0, 1].set_title("after the transient", fontsize=9)
    for ax in axs.ravel():
        ax.grid(alpha=0.3)
    for ax in axs[1]:
        ax.set_xlabel(ta.label)
    ta.mark_segments(axs[:, 0])
    cap = ("Sliding variables: S [m/s] of the position loop (NED axes) and X [rad/s] of the attitude loop (FRD "
           "body axes)" + (", over the whole run (left) and zoomed after the transient (right)" if zoom else "")
           + ". On the sliding surface both are 0.")
    return _finish(fig), cap


def _estimate_axis(ax, t, y, bounds, truth, nominal, unit, label):
    unit = unit.replace("^2", "²")
    const = len(y) and np.ptp(y[np.isfinite(y)]) == 0
    ax.plot(t, y, color="C0", lw=1.5,
            label=f"{label}, final {y[-1]:.4g} {unit}" + (" (constant over the run)" if const else ""))
    span = [v for v in (*(bounds or ()), truth, nominal, np.nanmin(y), np.nanmax(y)) if v is not None]
    if bounds:
        lo, hi = bounds
        ax.axhspan(lo, hi, color="tab:green", alpha=0.06)
        ax.axhline(lo, label=f"bounds [{lo:g}, {hi:g}] {unit}", **LIMIT_STYLE)
        ax.axhline(hi, **LIMIT_STYLE)
    if truth is not None:
        ax.axhline(truth, label=f"truth {truth:g} {unit}", **TRUTH_STYLE)
    if nominal is not None:
        ax.axhline(nominal, color="0.5", ls=":", lw=1.2, label=f"nominal (told) {nominal:g} {unit}")
    lo, hi = min(span), max(span)
    pad = 0.08 * (hi - lo) if hi > lo else 0.1 * abs(hi) or 1.0
    ax.set_ylim(lo - pad, hi + pad)
    ax.set_ylabel(f"{label} [{unit}]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best", framealpha=0.9)


def estimates_figure(log, meta, ta):
    _need(log, "m_hat", "I_hat")
    t = ta.t
    b, tr, nom = meta.get("bounds") or {}, meta.get("truth") or {}, meta.get("nominal") or {}
    fig = _fig(meta["title"], "adaptive estimates", figsize=(12, 7))
    axs = fig.subplots(2, 2, sharex=True)
    _estimate_axis(axs[0, 0], t, log["m_hat"], b.get("mass_kg"), tr.get("mass_kg"), nom.get("mass_kg"), "kg",
                   r"$\hat{m}$ mass")
    ti, ni = tr.get("inertia_kg_m2"), nom.get("inertia_kg_m2")
    for i, ax in enumerate((axs[0, 1], axs[1, 0], axs[1, 1])):
        _estimate_axis(ax, t, log["I_hat"][:, i], b.get("inertia_kg_m2"), ti[i] if ti else None,
                       ni[i] if ni else None, "kg m^2", rf"$\hat{{I}}_{'xyz'[i]}$ inertia")
    for ax in axs[1]:
        ax.set_xlabel(ta.label)
    ta.mark_segments(axs[:, 0])
    known = [w for w, v in (("bounds", b), ("truth", tr)) if v]
    cap = ("Mass estimate m̂ [kg] and the diagonal inertia estimate Î [kg m²] per FRD body axis, with the "
           "bounds they are projected onto (dashed red, admissible band shaded), the nominal value the controller "
           "was told (dotted) and the true value (dash-dot).")
    if len(known) < 2:
        cap += f" Not known for this run: {', '.join(w for w in ('bounds', 'truth') if w not in known)}."
    return _finish(fig), cap


def force_estimates_figure(log, meta, ta):
    """The ASMC's force-disturbance estimate d_hat [N] (NED) and linear-drag estimate [N s/m] per world axis."""
    _need(log, "d_hat", "drag_hat")
    if not (np.any(log["d_hat"] != 0.0) or np.any(log["drag_hat"] != 0.0)):
        raise Skip("this controller has no force or drag estimate (or both are off: gamma_d = gamma_drag = 0)")
    t = ta.t
    fig = _fig(meta["title"], "force-disturbance and drag estimates", figsize=(12, 6))
    axs = fig.subplots(2, 1, sharex=True)
    colors = ("C0", "C1", "C2")
    for i in range(3):
        axs[0].plot(t, log["d_hat"][:, i], color=colors[i], lw=1.2, label=rf"$\hat{{d}}_{'NED'[i]}$")
        if "force_true_n" in log and np.any(log["force_true_n"][:, i] != 0.0):
            axs[0].plot(t, log["force_true_n"][:, i], color=colors[i], lw=0.8, alpha=0.5, ls="-.",
                        label=f"true {'NED'[i]} (wind share of the drag + d(t))")
        axs[1].plot(t, log["drag_hat"][:, i], color=colors[i], lw=1.2, label=rf"$\hat{{D}}_{'NED'[i]}$")
    axs[0].set_ylabel("d_hat [N]")
    axs[1].set_ylabel("drag estimate [N s/m]")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best", framealpha=0.9)
    axs[1].set_xlabel(ta.label)
    ta.mark_segments(axs)
    cap = ("World-frame (NED) force estimate d̂ [N] (wind, CoG offset, trim) and the linear-drag estimate D̂ "
           "[N s/m] per world axis, force model d̂ − D̂ ⊙ v (docs/theory.md, A13–A15); the true external force "
           "(dash-dot) where the simulator knows it.")
    return _finish(fig), cap


def _tilt_deg(q: np.ndarray) -> np.ndarray:
    """Angle between the body z axis (thrust is along -z) and the world z axis [deg], q = [x, y, z, w]."""
    c = 1.0 - 2.0 * (q[:, 0] ** 2 + q[:, 1] ** 2)
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def thrust_tilt_figure(log, meta, ta):
    _need(log, "thrust_n")
    t = ta.t
    lim = meta.get("limits") or {}
    flags = log.get("flags")
    rows = ["thrust"] + (["u"] if "u_thrust" in log else []) + (["tilt"] if "q" in log or "q_d" in log else [])
    fig = _fig(meta["title"], "collective thrust and tilt against their limits", figsize=(11, 2.6 * len(rows) + 1))
    axs = np.atleast_1d(fig.subplots(len(rows), 1, sharex=True))
    ax = axs[0]
    ax.plot(t, log["thrust_n"], color="C0", lw=1.2, label="thrust command (controller)")
    if "thrust_logged_n" in log:
        ax.plot(t, log["thrust_logged_n"], color="C1", lw=0.9, ls="--", label="thrust sent in the flight (log)")
    thr = lim.get("thrust_n")
    if thr:
        _limit_lines(ax, thr[0], thr[1], f"limits [{_num(thr[0])}, {_num(thr[1])}] N" if thr[1] is not None
                     else f"min {_num(thr[0])} N (no upper limit)")
    if flags is not None:
        _sat_spans(ax, t, flags[:, 0], "thrust")
    ax.set_ylabel("thrust [N]")
    k = 1
    if "u" in rows:
        axs[k].plot(t, log["u_thrust"], color="C4", lw=1, label="normalized thrust sent")
        _limit_lines(axs[k], 0.0, 1.0, "range [0, 1]")
        axs[k].set_ylabel("normalized thrust [-]")
        k += 1
    if "tilt" in rows:
        ax = axs[k]
        top = [lim.get("tilt_max_deg") or 0.0]
        if "q_d" in log:
            top.append(np.nanmax(_tilt_deg(log["q_d"])))
            ax.plot(t, _tilt_deg(log["q_d"]), color="C2", lw=1.8, alpha=0.7, label="tilt desired (q_d)")
        if "q" in log:
            top.append(np.nanmax(_tilt_deg(log["q"])))
            ax.plot(t, _tilt_deg(log["q"]), color="k", lw=0.6, label="tilt of the vehicle")
        if lim.get("tilt_max_deg") is not None:
            ax.axhline(lim["tilt_max_deg"], label=f"tilt limit {lim['tilt_max_deg']:g}°", **LIMIT_STYLE)
        if flags is not None:
            _sat_spans(ax, t, flags[:, 1], "tilt")
        ax.set_ylabel("tilt from vertical [deg]")
        ax.set_ylim(0, 1.1 * max(max(top), 1.0))
    for a in axs:
        a.grid(alpha=0.3)
        _legend_right(a)
    axs[-1].set_xlabel(ta.label)
    ta.mark_segments(axs)
    cap = "Collective thrust [N] against the controller's thrust limits (dashed red)"
    cap += ", the normalized thrust sent to the autopilot" if "u" in rows else ""
    cap += ", and the tilt of the thrust axis from vertical [deg] against the tilt limit" if "tilt" in rows else ""
    cap += ". Red shading: the limit was active."
    if not thr:
        cap += " Thrust limits not known for this run."
    return _finish(fig), cap


def rates_torques_figure(log, meta, ta):
    _need(log, "rates_cmd")
    t = ta.t
    lim = meta.get("limits") or {}
    flags = log.get("flags")
    has_tq = "torque_nm" in log and np.isfinite(log["torque_nm"]).any()
    nrow = 2 if has_tq else 1
    fig = _fig(meta["title"], "body rates" + (" and torques" if has_tq else "") + " against their limits",
               figsize=(13, 3.6 * nrow + 1))
    axs = np.atleast_2d(fig.subplots(nrow, 3, sharex=True))
    rmax = lim.get("rate_max_rad_s")
    tmax = lim.get("torque_max_nm")
    late = t >= (_after_transient(t, np.linalg.norm(log["e"], axis=1)) if "e" in log else t[0])
    what = "desired rate (controller)" if meta.get("output") == "torque" else "commanded rate (controller)"
    clipped = False
    for i, name in enumerate(BODY_AXES):
        ax = axs[0, i]
        ax.plot(t, log["rates_cmd"][:, i], color="C0", lw=1.8, alpha=0.8, label=what)
        if "w" in log:
            ax.plot(t, log["w"][:, i], color="k", lw=0.6, label="measured rate")
        if "rates_logged" in log:
            ax.plot(t, log["rates_logged"][:, i], color="C1", lw=0.9, ls="--", label="sent in the flight (log)")
        r_i = rmax[i] if rmax else None
        if r_i is not None:
            _limit_lines(ax, -r_i, r_i, f"±{r_i:g} rad/s")
        both = np.column_stack([log[k][:, i] for k in ("rates_cmd", "w", "rates_logged") if k in log])
        clipped |= _clip_transient(ax, t, np.nanmax(np.abs(both), axis=1), late, "rad/s", r_i)
        if flags is not None:
            _sat_spans(ax, t, flags[:, 2], "rate")
        ax.set_title(f"body rate {name}", fontsize=9)
        ax.set_ylabel("rate [rad/s]")
        if has_tq:
            ax = axs[1, i]
            ax.plot(t, log["torque_nm"][:, i], color="C2", lw=1, label="torque applied to the vehicle")
            limited = bool(tmax and tmax[i] is not None)
            if limited:
                _limit_lines(ax, -tmax[i], tmax[i], f"±{tmax[i]:g} N m")
            clipped |= _clip_transient(ax, t, log["torque_nm"][:, i], late, "N m", tmax[i] if limited else None)
            if flags is not None:
                _sat_spans(ax, t, flags[:, 3], "torque")
            ax.set_title(f"torque {name}" + ("" if limited else " (no torque limit configured)"), fontsize=9)
            ax.set_ylabel("torque [N m]")
    for ax in axs.ravel():
        ax.grid(alpha=0.3)
    for ax in axs[-1]:
        ax.set_xlabel(ta.label)
    ta.mark_segments(axs[0], names_on=0)
    _legend_below(fig, axs)
    cap = ("Body rates per FRD axis [rad/s]: the controller's command, the measured rate (black) and the rate limit "
           "(dashed red)")
    cap += "; the commands actually sent in the logged flight (orange dashed)" if "rates_logged" in log else ""
    if has_tq:
        cap += ". Below: the torque applied to the vehicle [N m] against the torque limit where one is configured"
    else:
        cap += (". Torques: not in this log (rates output over MAVLink: the autopilot's rate loop makes the "
                "torque)")
    if not rmax:
        cap += ". Rate limits not known for this run"
    if clipped:
        cap += (". Where a start-up spike would flatten the rest of the run, the axis is fitted to the run after "
                "the transient and the spike's peak is written in the corner")
    return _finish(fig), cap + ". Red shading: the limit was active."


def timing_figure(log, meta, ta):
    if meta.get("kind") == "sim":
        raise Skip("not applicable: in-process simulation")
    have = [k for k in ("state_age", "latency") if k in log and np.isfinite(log[k]).any()]
    if not have:
        raise Skip("not in this log: state_age, latency")
    fig = _fig(meta["title"], "control-loop timing", figsize=(11, 4))
    axs = np.atleast_1d(fig.subplots(1, len(have)))
    labels = {"state_age": "state age at the control step [ms]", "latency": "state-to-setpoint latency [ms]"}
    rate = (((meta.get("metrics") or {}).get("fly") or {}).get("loop") or {}).get("rate_hz")
    for ax, key in zip(axs, have):
        ms = 1e3 * log[key][np.isfinite(log[key])]
        ax.hist(ms, bins=80, color="C0")
        ax.set_yscale("log")
        for q, ls in ((50, "-"), (99, "--")):
            v = float(np.percentile(ms, q))
            ax.axvline(v, color="k", ls=ls, lw=1, label=f"p{q} {v:.3g} ms")
        ax.axvline(float(ms.max()), color="tab:red", ls=":", lw=1, label=f"max {ms.max():.3g} ms")
        if rate:
            ax.axvline(1e3 / rate, color="tab:orange", lw=1.5, label=f"control period {1e3 / rate:.3g} ms")
        ax.set_xlabel(labels[key])
        ax.set_ylabel("control steps (log scale)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    return _finish(fig), ("Histograms of the age of the vehicle state at each control step and of the time from "
                          "receiving the state to sending the setpoint [ms], with p50, p99, the maximum and "
                          "(where known) one control period.")


FIGURES = (
    ("path", "3-D path against the reference", path_figure),
    ("error", "Position error", error_figure),
    ("sliding", "Sliding variables", sliding_figure),
    ("estimates", "Mass and inertia estimates", estimates_figure),
    ("force_estimates", "Force-disturbance and drag estimates", force_estimates_figure),
    ("thrust_tilt", "Thrust and tilt", thrust_tilt_figure),
    ("rates_torques", "Body rates and torques", rates_torques_figure),
    ("timing", "Loop timing", timing_figure),
)

__all__ = ["FIGURES", "Skip", "TimeAxis"]
