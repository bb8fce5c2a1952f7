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


# The diagnostics record: one flat float64 array per update, the same layout for every controller, so that a
# log stores it in one copy and a kernel writes it without building Python objects.
REC_THRUST, REC_RATES, REC_TORQUE, REC_QD = 0, slice(1, 4), slice(4, 7), slice(7, 11)
REC_E, REC_S, REC_X, REC_QERR, REC_F = slice(11, 14), slice(14, 17), slice(17, 20), slice(20, 24), slice(24, 27)
REC_MHAT, REC_IHAT = 27, slice(28, 31)
REC_THRUST_SAT, REC_TILT_SAT, REC_RATE_SAT, REC_TORQUE_SAT, REC_ADAPTING, REC_LYAPUNOV = 31, 32, 33, 34, 35, 36
REC_LEN = 37


class Diagnostics:
    """What the controller saw and decided at one update (all SI, NED/FRD).  Every field is an owned copy
    (changing it changes nothing else, and nothing changes it).

    e: position error P - P_d [m]; S: position sliding variable [m/s]; X: attitude sliding variable
    [rad/s]; q_err: error quaternion Q~ = Q_d^-1 (x) Q [x, y, z, w]; F: virtual control force [N];
    m_hat [kg], I_hat [kg m^2]: current estimates (nominal values for non-adaptive controllers);
    *_sat: which limit was active; adapting: whether the estimates moved at this step; lyapunov: the
    controller's own Lyapunov value where it has one (NaN otherwise).
    Controllers without a sliding variable report their closest analogue (documented per controller).
    ``rec`` is the flat record (layout REC_* above).
    """

    __slots__ = ("rec",)

    def __init__(self, rec: np.ndarray):
        self.rec = rec

    e = property(lambda self: self.rec[REC_E].copy())
    S = property(lambda self: self.rec[REC_S].copy())
    X = property(lambda self: self.rec[REC_X].copy())
    q_err = property(lambda self: self.rec[REC_QERR].copy())
    F = property(lambda self: self.rec[REC_F].copy())
    m_hat = property(lambda self: float(self.rec[REC_MHAT]))
    I_hat = property(lambda self: self.rec[REC_IHAT].copy())
    thrust_sat = property(lambda self: bool(self.rec[REC_THRUST_SAT] > 0.5))
    tilt_sat = property(lambda self: bool(self.rec[REC_TILT_SAT] > 0.5))
    rate_sat = property(lambda self: bool(self.rec[REC_RATE_SAT] > 0.5))
    torque_sat = property(lambda self: bool(self.rec[REC_TORQUE_SAT] > 0.5))
    adapting = property(lambda self: bool(self.rec[REC_ADAPTING] > 0.5))
    lyapunov = property(lambda self: float(self.rec[REC_LYAPUNOV]))

    @property
    def saturated(self) -> bool:
        return bool(self.rec[REC_THRUST_SAT:REC_TORQUE_SAT + 1].any())


class Command:
    """Controller output at time t [s].

    thrust_n: collective thrust along body -z [N] (always >= 0); rates: body FRD rates [rad/s] or None
    (torque output); torque: body FRD torque [N m] or None (rates output); q_d: desired attitude
    [x, y, z, w] body->NED; diag: the Diagnostics of this update.  Each is an owned copy: a caller may keep
    or change it, and neither a later update nor another reader sees the difference.  ``rec`` is the raw
    record itself (layout REC_*), for code that logs whole records (one array copy per step).
    """

    __slots__ = ("t", "rec", "torque_mode")

    def __init__(self, t: float, rec: np.ndarray, torque_mode: bool):
        self.t = t
        self.rec = rec
        self.torque_mode = torque_mode

    @staticmethod
    def make(t: float, thrust_n: float, rates=None, torque=None, q_d=(0.0, 0.0, 0.0, 1.0)) -> "Command":
        """A command built from values (for code without a kernel); the diagnostics fields are zero/NaN."""
        rec = np.zeros(REC_LEN)
        rec[REC_LYAPUNOV] = np.nan
        rec[REC_THRUST] = thrust_n
        rec[REC_QD] = q_d
        if torque is not None:
            rec[REC_TORQUE] = torque
        if rates is not None:
            rec[REC_RATES] = rates
        return Command(t, rec, torque is not None)

    @property
    def thrust_n(self) -> float:
        return float(self.rec[REC_THRUST])

    @property
    def rates(self) -> np.ndarray | None:
        return None if self.torque_mode else self.rec[REC_RATES].copy()

    @property
    def torque(self) -> np.ndarray | None:
        return self.rec[REC_TORQUE].copy() if self.torque_mode else None

    @property
    def q_d(self) -> np.ndarray:
        return self.rec[REC_QD].copy()

    @property
    def diag(self) -> Diagnostics:
        return Diagnostics(self.rec[:REC_LEN].copy())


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
