"""The interface every controller implements, in the RotorPy shape ``update(t, state, ref) -> Command``.

A controller is a small pure object: parameters in, estimates as inspectable state, no clock and no I/O.
It produces collective thrust [N] plus EITHER body rates [rad/s] (what PX4/ArduPilot accept over MAVLink;
the autopilot's rate loop makes the torque) OR body torque [N m] (where we own the rate loop: the in-process
simulation of the paper's study).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from offboard.config import ConfigError, Section
from offboard.state import Reference, VehicleState

OUTPUTS = ("rates", "torque")


@dataclass(slots=True)
class Diagnostics:
    """What the controller saw and decided at one update (all SI, NED/FRD).

    e: position error P - P_d [m]; S: position sliding variable [m/s]; X: attitude sliding variable
    [rad/s]; q_err: error quaternion Q~ = Q_d^-1 (x) Q [x, y, z, w]; F: virtual control force [N];
    m_hat [kg], I_hat [kg m^2]: current estimates (nominal values for non-adaptive controllers);
    *_sat: which limit was active; adapting: whether the estimates moved at this step.
    Controllers without a sliding variable report their closest analogue (documented per controller).
    """

    e: np.ndarray
    S: np.ndarray
    X: np.ndarray
    q_err: np.ndarray
    F: np.ndarray
    m_hat: float
    I_hat: np.ndarray
    thrust_sat: bool = False
    tilt_sat: bool = False
    rate_sat: bool = False
    torque_sat: bool = False
    adapting: bool = False
    lyapunov: float = float("nan")


@dataclass(slots=True)
class Command:
    """Controller output at time t [s].

    thrust_n: collective thrust along body -z [N] (always >= 0); rates: body FRD rates [rad/s] or None;
    torque: body FRD torque [N m] or None; q_d: desired attitude [x, y, z, w] body->NED.
    """

    t: float
    thrust_n: float
    rates: np.ndarray | None
    torque: np.ndarray | None
    q_d: np.ndarray
    diag: Diagnostics


@dataclass(frozen=True)
class Limits:
    """Actuation limits the controller respects (and freezes adaptation against).

    thrust_n: (min, max) collective [N]; tilt_max_rad: max angle of the thrust axis from vertical;
    rate_max_rad_s: per-axis |body rate command|; torque_max_nm: per-axis |torque command|.
    """

    thrust_n: tuple[float, float] = (0.0, float("inf"))
    tilt_max_rad: float = np.deg2rad(89.0)
    rate_max_rad_s: tuple[float, float, float] = (float("inf"),) * 3
    torque_max_nm: tuple[float, float, float] = (float("inf"),) * 3


@dataclass(frozen=True)
class ControllerSetup:
    """What every controller shares: its output kind, rate, the nominal (believed) model and limits.

    nominal_* are what the controller is told about the vehicle -- deliberately not the truth.
    *_bounds are the known intervals the adaptive estimates are projected onto.
    """

    output: str = "torque"
    rate_hz: float = 250.0
    nominal_mass_kg: float = 1.0
    nominal_inertia_kg_m2: tuple[float, float, float] = (0.01, 0.01, 0.01)
    gravity_m_s2: float = 9.80665
    mass_bounds_kg: tuple[float, float] = (0.5, 2.0)
    inertia_bounds_kg_m2: tuple[float, float] = (0.001, 0.1)
    limits: Limits = field(default_factory=Limits)

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz


def setup_from_section(sec: Section) -> ControllerSetup:
    """Parse the shared part of a ``controller:`` section (gains are read by each controller)."""
    sec.check_keys({"type", "output", "rate_hz", "nominal", "bounds", "limits", "gains"})
    nom = sec.section("nominal")
    nom.check_keys({"mass_kg", "inertia_kg_m2", "gravity_m_s2"})
    bnd = sec.section("bounds")
    bnd.check_keys({"mass_kg", "inertia_kg_m2"})
    mb = bnd.vector("mass_kg", 2)
    ib = bnd.vector("inertia_kg_m2", 2)
    m0 = nom.positive("mass_kg")
    i0 = tuple(nom.vector("inertia_kg_m2", 3, positive=True))
    if not 0 < mb[0] <= m0 <= mb[1]:
        raise bnd.error("mass_kg", f"must satisfy 0 < min <= nominal ({m0}) <= max, got {mb}")
    if not (0 < ib[0] <= min(i0) and max(i0) <= ib[1]):
        raise bnd.error("inertia_kg_m2", f"must satisfy 0 < min <= nominal {list(i0)} <= max, got {ib}")
    lim = sec.section("limits", {})
    lim.check_keys({"thrust_n", "tilt_max_deg", "rate_max_rad_s", "torque_max_nm"})
    thr = lim.vector("thrust_n", 2, [0.0, 1e9])
    if not 0 <= thr[0] < thr[1]:
        raise lim.error("thrust_n", f"must satisfy 0 <= min < max, got {thr}")
    tilt = lim.number("tilt_max_deg", 89.0, lo=1.0, hi=89.0)
    limits = Limits(
        thrust_n=(thr[0], thr[1]),
        tilt_max_rad=float(np.deg2rad(tilt)),
        rate_max_rad_s=tuple(lim.vector("rate_max_rad_s", 3, [1e9] * 3, positive=True)),  # type: ignore
        torque_max_nm=tuple(lim.vector("torque_max_nm", 3, [1e9] * 3, positive=True)),  # type: ignore
    )
    return ControllerSetup(
        output=sec.string("output", "torque", choices=OUTPUTS),
        rate_hz=sec.number("rate_hz", 250.0, lo=10.0, hi=10000.0),
        nominal_mass_kg=m0,
        nominal_inertia_kg_m2=i0,  # type: ignore[arg-type]
        gravity_m_s2=nom.positive("gravity_m_s2", 9.80665),
        mass_bounds_kg=(mb[0], mb[1]),
        inertia_bounds_kg_m2=(ib[0], ib[1]),
        limits=limits,
    )


class Controller:
    """Base class. Subclasses implement ``update``; ``reset``/``activate`` give a bumpless start."""

    name = "base"

    def __init__(self, setup: ControllerSetup, gains: Section | None = None):
        if setup.output not in OUTPUTS:
            raise ConfigError(f"controller.output must be one of {OUTPUTS}, got {setup.output!r}")
        self.setup = setup

    def reset(self, state: VehicleState) -> None:
        """Forget internal state (integrators, filters) and re-initialise the estimates to nominal."""

    def activate(self, last: Command | None) -> None:
        """Called when the controller takes over from another source of commands (bumpless start)."""

    def update(self, t: float, state: VehicleState, ref: Reference) -> Command:
        raise NotImplementedError
