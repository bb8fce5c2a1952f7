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
REC_DHAT, REC_DRAG = slice(37, 40), slice(40, 43)
REC_VBIAS = slice(43, 46)  # the velocity correction the position loop used [m/s, NED] (A17; zero when off)
# the attitude loop's terms (ASMC; zero for the others) [rad/s, body FRD]: the feed-forward R(Q~)^T Omega_d (A7),
# the coupling sat_kappa((T/k_q) Pi^T sat(S)) (A9) and the heading-consistency rate delta_hat e3 (A18); the
# body-rate command is omega_d - k_beta q~ + coupling - heading_offset
REC_WD, REC_CPL, REC_HOFF = slice(46, 49), slice(49, 52), slice(52, 55)
REC_LEN = 55


def checked_record_length(n: int, module: str) -> int:
    """``n``, which a kernel module writes as a literal record length, checked against REC_LEN.  numba caches a
    kernel per source file and freezes the globals it reads from other modules: a kernel that read REC_LEN
    from here would keep the old length from its cache after REC_LEN changed.  A literal in the kernel's own
    file changes that file, and this check at import says where."""
    if n != REC_LEN:
        raise ImportError(f"{module}: its record length literal {n} is not REC_LEN = {REC_LEN} "
                          "(offboard/control/base.py): update the literal there")
    return n


# The record's named columns, as every log (offboard sim, offboard fly's controller.csv, replay, report) stores
# them: name -> index or slice of the record.  Units: offboard/runtime/csvlog.py UNITS.
REC_FIELDS = {
    "S": REC_S, "X": REC_X, "q_err": REC_QERR, "q_d": REC_QD, "F": REC_F, "m_hat": REC_MHAT, "I_hat": REC_IHAT,
    "d_hat": REC_DHAT, "drag_hat": REC_DRAG, "v_bias": REC_VBIAS, "thrust_n": REC_THRUST, "rates_cmd": REC_RATES,
    "omega_d": REC_WD, "coupling": REC_CPL, "heading_offset": REC_HOFF,
    "flags": slice(REC_THRUST_SAT, REC_TORQUE_SAT + 1),
}


class Diagnostics:
    """What the controller saw and decided at one update (all SI, NED/FRD).  Every field is an owned copy
    (changing it changes nothing else, and nothing changes it).

    e: position error P - P_d [m]; S: position sliding variable [m/s]; X: attitude sliding variable
    [rad/s]; q_err: error quaternion Q~ = Q_d^-1 (x) Q [x, y, z, w]; F: virtual control force [N];
    m_hat [kg], I_hat [kg m^2]: current estimates (nominal values for non-adaptive controllers);
    d_hat [N]: world-frame (NED) force-disturbance estimate; drag_hat [N s/m]: linear-drag estimate per world
    axis (both zero for controllers that have none);
    omega_d, coupling, heading_offset [rad/s, body FRD]: the ASMC's feed-forward R(Q~)^T Omega_d, its coupling
    term and the heading-consistency rate it subtracts (A7, A9, A18; zero for the others);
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
    d_hat = property(lambda self: self.rec[REC_DHAT].copy())
    drag_hat = property(lambda self: self.rec[REC_DRAG].copy())
    omega_d = property(lambda self: self.rec[REC_WD].copy())
    coupling = property(lambda self: self.rec[REC_CPL].copy())
    heading_offset = property(lambda self: self.rec[REC_HOFF].copy())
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
    nominal_force_n [N]: the initial world-frame (NED) force-disturbance estimate; force_bound_n [N]: |d_hat_i|
    <= force_bound_n[i] (None: half the nominal weight on every axis).  nominal_drag_n_s_m [N s/m]: initial
    linear-drag estimate per world axis; drag_bounds_n_s_m: (min, max) of every axis (None: [0, 2 m0 / 1 s]).
    """

    output: str = "torque"
    rate_hz: float = 250.0
    nominal_mass_kg: float = 1.0
    nominal_inertia_kg_m2: tuple[float, float, float] = (0.01, 0.01, 0.01)
    gravity_m_s2: float = 9.80665
    mass_bounds_kg: tuple[float, float] = (0.5, 2.0)
    inertia_bounds_kg_m2: tuple[float, float] = (0.001, 0.1)
    limits: Limits = field(default_factory=Limits)
    nominal_force_n: tuple[float, float, float] = (0.0, 0.0, 0.0)
    force_bound_n: tuple[float, float, float] | None = None
    nominal_drag_n_s_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    drag_bounds_n_s_m: tuple[float, float] | None = None

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def force_bounds(self) -> tuple[float, float, float]:
        """|d_hat_i| bound [N] per world axis (the default: half the nominal weight)."""
        if self.force_bound_n is not None:
            return self.force_bound_n
        return (0.5 * self.nominal_mass_kg * self.gravity_m_s2,) * 3

    @property
    def drag_bounds(self) -> tuple[float, float]:
        """(min, max) of every drag-estimate axis [N s/m] (the default: [0, 2 * nominal mass / 1 s])."""
        if self.drag_bounds_n_s_m is not None:
            return self.drag_bounds_n_s_m
        return (0.0, 2.0 * self.nominal_mass_kg)


def setup_from_section(sec: Section) -> ControllerSetup:
    """Parse the shared part of a ``controller:`` section (gains are read by each controller)."""
    sec.check_keys({"type", "output", "rate_hz", "nominal", "bounds", "limits", "gains"})
    nom = sec.section("nominal")
    nom.check_keys({"mass_kg", "inertia_kg_m2", "gravity_m_s2", "force_disturbance_n", "drag_n_s_m"})
    bnd = sec.section("bounds")
    bnd.check_keys({"mass_kg", "inertia_kg_m2", "force_disturbance_n", "drag_n_s_m"})
    mb = bnd.vector("mass_kg", 2)
    ib = bnd.vector("inertia_kg_m2", 2)
    m0 = nom.positive("mass_kg")
    i0 = tuple(nom.vector("inertia_kg_m2", 3, positive=True))
    if not 0 < mb[0] <= m0 <= mb[1]:
        raise bnd.error("mass_kg", f"must satisfy 0 < min <= nominal ({m0}) <= max, got {mb}")
    if not (0 < ib[0] <= min(i0) and max(i0) <= ib[1]):
        raise bnd.error("inertia_kg_m2", f"must satisfy 0 < min <= nominal {list(i0)} <= max, got {ib}")
    g0 = nom.positive("gravity_m_s2", 9.80665)
    d0 = tuple(nom.vector("force_disturbance_n", 3, [0.0] * 3))
    fb = tuple(bnd.vector("force_disturbance_n", 3, [0.5 * m0 * g0] * 3, positive=True))
    if any(abs(a) > b for a, b in zip(d0, fb)):
        raise nom.error("force_disturbance_n", f"must lie within bounds.force_disturbance_n {list(fb)}, got {list(d0)}")
    D0 = tuple(nom.vector("drag_n_s_m", 3, [0.0] * 3))
    db = bnd.vector("drag_n_s_m", 2, [0.0, 2.0 * m0])
    if not 0 <= db[0] <= min(D0) and max(D0) <= db[1]:
        raise bnd.error("drag_n_s_m", f"must satisfy 0 <= min <= nominal {list(D0)} <= max, got {db}")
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
        gravity_m_s2=g0,
        mass_bounds_kg=(mb[0], mb[1]),
        inertia_bounds_kg_m2=(ib[0], ib[1]),
        limits=limits,
        nominal_force_n=d0,  # type: ignore[arg-type]
        force_bound_n=fb,  # type: ignore[arg-type]
        nominal_drag_n_s_m=D0,  # type: ignore[arg-type]
        drag_bounds_n_s_m=(db[0], db[1]),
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
