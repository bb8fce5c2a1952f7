"""Plots of a flight (matplotlib, no display): tracking, estimates, commands and loop timing, with units."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def flight_plots(flog: dict, run_dir: Path, metrics: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    t = flog["t_plan"]
    files = []
    plan = metrics["fly"]["plan"]

    def segments(ax):
        for s in plan:
            ax.axvline(s["start_s"], color="0.8", lw=0.8, zorder=0)
        if plan:
            top = ax.get_ylim()[1]
            for s in plan:
                ax.text(s["start_s"], top, " " + s["segment"], fontsize=7, va="top", color="0.4")

    fig, axs = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for i, name in enumerate(("north", "east", "down")):
        axs[i].plot(t, flog["p_ref"][:, i], "k--", lw=1, label="reference")
        axs[i].plot(t, flog["p"][:, i], lw=1.2, label="vehicle")
        axs[i].set_ylabel(f"{name} [m]")
        segments(axs[i])
    axs[0].legend(loc="lower left", fontsize=8)
    axs[3].semilogy(t, np.maximum(np.linalg.norm(flog["e"], axis=1), 1e-5), lw=1)
    axs[3].axhline(0.05, color="r", lw=0.8, ls=":", label="0.05 m")
    axs[3].set_ylabel("|e| [m]")
    axs[3].set_xlabel("plan time [s]")
    axs[3].legend(loc="upper right", fontsize=8)
    fig.suptitle(f"{metrics['scenario']} / {metrics['mission']}: tracking over MAVLink ({metrics['fly']['autopilot']})")
    fig.tight_layout()
    files.append(_save(fig, run_dir / "tracking.png", plt))

    fig, axs = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    axs[0].plot(t, flog["m_hat"], lw=1.2, label="m_hat")
    if metrics.get("true_mass_kg") is not None:
        axs[0].axhline(metrics["true_mass_kg"], color="k", ls="--", lw=0.8, label="true")
    axs[0].set_ylabel("mass [kg]")
    axs[0].legend(fontsize=8)
    axs[1].plot(t, flog["thrust_n"], lw=1)
    axs[1].set_ylabel("thrust [N]")
    ax2 = axs[1].twinx()
    ax2.plot(t, flog["u_thrust"], lw=0.6, color="0.5")
    ax2.set_ylabel("normalized thrust [-]", color="0.4")
    for i, name in enumerate(("roll", "pitch", "yaw")):
        axs[2].plot(t, flog["rates_cmd"][:, i], lw=0.8, label=name)
    axs[2].set_ylabel("commanded rate [rad/s]")
    axs[2].set_xlabel("plan time [s]")
    axs[2].legend(fontsize=8, ncol=3)
    for ax in axs:
        segments(ax)
    fig.tight_layout()
    files.append(_save(fig, run_dir / "estimates_and_commands.png", plt))

    fig, axs = plt.subplots(1, 2, figsize=(10, 3.5))
    axs[0].hist(1e3 * flog["state_age"], bins=60)
    axs[0].set_xlabel("state age at the step [ms]")
    axs[0].set_ylabel("steps")
    lat = flog["latency"]
    axs[1].hist(1e3 * lat[np.isfinite(lat)], bins=60)  # (NaN: a step whose setpoint was not sent)
    axs[1].set_xlabel("state-to-setpoint latency [ms]")
    fig.suptitle(f"control loop: {metrics['fly']['loop']['mode']}, {metrics['fly']['loop']['rate_hz']:g} Hz")
    fig.tight_layout()
    files.append(_save(fig, run_dir / "loop_timing.png", plt))
    return files


def _save(fig, path: Path, plt) -> str:
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return str(path)


__all__ = ["flight_plots"]
