"""``sitl-mock``: a PX4-faithful (or ArduPilot-flavoured) MAVLink quadrotor on PX4 SITL's UDP ports.

    sitl-mock                                   # PX4 SITL ports: MAVSDK udpin://0.0.0.0:14540, QGC on 14550
    sitl-mock --instance 1                      # like px4 -i 1: ports +1, sysid 2
    sitl-mock --lockstep --log run.tlog --seed 3 --duration 60
    sitl-mock --link udpin://0.0.0.0:14560 --loss-down 0.1 --latency-ms 30 --payload-drop 20:2.5

Bad flag values exit with status 2 and a message naming the flag.  See docs/mock.md.
"""

from __future__ import annotations

import argparse
import logging
import math
import re
import sys

from sitl_mock.link_faults import (
    BatterySag, LinkFaultSpec, LinkFaults, MotorLoss, PayloadDrop, VehicleFaults, WindChange,
)
from sitl_mock.server import DEFAULT_VEHICLE, LinkSpec


# -- argument types (argparse turns ArgumentTypeError into "argument --flag: message", exit 2) ----------
def _num(s: str) -> float:
    try:
        v = float(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {s!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {s!r}")
    return v


def probability(s: str) -> float:
    v = _num(s)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be a probability in [0, 1], got {s!r}")
    return v


def nonneg(s: str) -> float:
    v = _num(s)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {s!r}")
    return v


def positive(s: str) -> float:
    v = _num(s)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {s!r}")
    return v


def nonneg_int(s: str) -> int:
    try:
        v = int(s)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {s!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {s!r}")
    return v


def link_url(s: str) -> LinkSpec:
    try:
        return LinkSpec.parse(s)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def _vec(s: str, n: int, what: str) -> tuple:
    parts = s.split(",")
    if len(parts) != n:
        raise argparse.ArgumentTypeError(f"{what}: expected {n} comma-separated numbers, got {s!r}")
    return tuple(_num(p) for p in parts)


def home(s: str) -> tuple:
    lat, lon, alt = _vec(s, 3, "LAT,LON,ALT")
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError(f"latitude must be in [-90, 90] and longitude in [-180, 180], got {s!r}")
    return lat, lon, alt


def param(s: str) -> tuple:
    if "=" not in s:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {s!r}")
    name, val = s.split("=", 1)
    name = name.strip().upper()
    if not re.fullmatch(r"[A-Z0-9_]{1,16}", name):
        raise argparse.ArgumentTypeError(f"parameter name must be 1-16 characters A-Z, 0-9, _; got {name!r}")
    try:
        v: float | int = int(val, 0) if re.fullmatch(r"[+-]?(0x[0-9a-fA-F]+|\d+)", val.strip()) else float(val)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{name}: value is not a number: {val!r}") from None
    if isinstance(v, float) and not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{name}: value must be finite, got {val!r}")
    return name, v


def sensor_noise(s: str) -> tuple:
    v = _vec(s, 4, "POS_M,VEL_M_S,ATT_RAD,GYRO_RAD_S")
    if min(v) < 0:
        raise argparse.ArgumentTypeError(f"standard deviations must be >= 0, got {s!r}")
    return v


def gyro_bias(s: str) -> tuple:
    return _vec(s, 3, "X,Y,Z")


def wind(s: str) -> WindChange:
    """[T:]N,E,D[:GUST_STD[:TAU]]"""
    parts = s.split(":")
    t = 0.0
    if parts and "," not in parts[0]:
        t = nonneg(parts.pop(0))
    if not parts:
        raise argparse.ArgumentTypeError(f"expected [T:]N,E,D[:GUST_STD[:TAU]], got {s!r}")
    mean = _vec(parts.pop(0), 3, "wind N,E,D")
    std = 0.0
    tau = 2.0
    if parts:
        std = nonneg(parts.pop(0))
    if parts:
        tau = positive(parts.pop(0))
    if parts:
        raise argparse.ArgumentTypeError(f"expected [T:]N,E,D[:GUST_STD[:TAU]], got {s!r}")
    return WindChange(t, mean, (std, std, std), tau)


def payload_drop(s: str) -> PayloadDrop:
    parts = s.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected T:KG (time [s], new mass [kg]), got {s!r}")
    return PayloadDrop(nonneg(parts[0]), positive(parts[1]))


def motor_loss(s: str) -> MotorLoss:
    parts = s.split(":")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected T:I:EFF (time [s], motor 1-4, efficiency 0-1), got {s!r}")
    t = nonneg(parts[0])
    try:
        i = int(parts[1])
    except ValueError:
        raise argparse.ArgumentTypeError(f"motor must be 1, 2, 3 or 4, got {parts[1]!r}") from None
    if i not in (1, 2, 3, 4):
        raise argparse.ArgumentTypeError(f"motor must be 1, 2, 3 or 4, got {parts[1]!r}")
    return MotorLoss(t, i, probability(parts[2]))


def outage(s: str) -> tuple[float, float]:
    parts = s.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected T:DUR (start [s], duration [s]), got {s!r}")
    t0, dur = nonneg(parts[0]), positive(parts[1])
    return (t0, dur)


def battery_sag(s: str) -> BatterySag:
    parts = s.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected T:VOLTS (time [s], voltage drop [V]), got {s!r}")
    return BatterySag(nonneg(parts[0]), nonneg(parts[1]))


# -- the parser ----------------------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="sitl-mock", description=__doc__.split("\n\n")[0].strip().replace("``", ""),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="Times are vehicle time in seconds since boot.  Link faults apply to every link; the plain flag "
               "sets both directions, -up (client to vehicle) / -down (vehicle to client) one.")
    g = ap.add_argument_group("links and identity")
    g.add_argument("--instance", type=nonneg_int, default=0, metavar="N",
                   help="PX4 SITL instance: ports 14580+N / 14540+N (offboard) and 18570+N / 14550 (GCS), "
                        "sysid N+1 (default 0)")
    g.add_argument("--link", type=link_url, action="append", metavar="URL",
                   help="udpin://HOST:PORT, udpout://HOST:PORT or udp://[HOST:]PORT@HOST:PORT; repeatable; "
                        "replaces the default links")
    g.add_argument("--personality", choices=("px4", "ardupilot"), default="px4")
    g.add_argument("--param", type=param, action="append", metavar="NAME=VALUE", help="autopilot parameter "
                   "(repeatable), e.g. COM_OF_LOSS_T=2")
    g.add_argument("--home", type=home, metavar="LAT,LON,ALT", help="home position (deg, deg, m AMSL)")
    g = ap.add_argument_group("vehicle and time")
    g.add_argument("--config", default=DEFAULT_VEHICLE, metavar="VEHICLE.yaml",
                   help=f"true vehicle (default {DEFAULT_VEHICLE}, found relative to the repository)")
    g.add_argument("--speed", type=positive, default=1.0, metavar="X", help="real-time factor (default 1)")
    g.add_argument("--lockstep", action="store_true",
                   help="advance only as the controller answers each state message with a setpoint")
    g.add_argument("--lockstep-timeout", type=positive, default=0.5, metavar="S",
                   help="wall seconds to wait for an answer before advancing anyway (default 0.5)")
    g.add_argument("--lockstep-period", type=positive, default=0.004, metavar="S",
                   help="vehicle time per answer (default 0.004 = 250 Hz)")
    g.add_argument("--seed", type=nonneg_int, default=0, help="seed of every random process (default 0)")
    g.add_argument("--duration", type=nonneg, metavar="S", help="exit after S seconds of vehicle time")
    g.add_argument("--estimator", choices=("measured", "ideal"), default="measured",
                   help="what the autopilot publishes: measured (default: the personality's estimator as measured "
                        "on the real one: PX4 SIH's EKF2, 125 Hz samples with cm-level noise; ArduCopter SITL's "
                        "EKF3, sub-mm noise; and a boot phase) or ideal (the true state at every step, valid at "
                        "boot)")
    g.add_argument("--boot-s", type=nonneg, default=1.0, metavar="S",
                   help="estimator boot phase: no valid position (arming refused) for S seconds, then the GPS "
                        "fusion jump (default 1; the real PX4 SIH takes ~35, ArduCopter ~43)")
    g = ap.add_argument_group("link faults (seeded)")
    for name, typ, what in (("loss", probability, "datagram loss probability"),
                            ("latency-ms", nonneg, "added latency [ms]"),
                            ("jitter-ms", nonneg, "latency jitter, +- [ms]"),
                            ("duplicate", probability, "duplication probability"),
                            ("reorder", probability, "probability a datagram is held back 20 ms and overtaken"),
                            ("corrupt", probability, "probability a datagram gets a flipped byte")):
        g.add_argument(f"--{name}", type=typ, metavar="V", help=f"{what}, both directions")
        g.add_argument(f"--{name.replace('-ms', '')}-up{'-ms' if name.endswith('-ms') else ''}", type=typ,
                       metavar="V", dest=f"{name.replace('-', '_')}_up", help="  client -> vehicle only")
        g.add_argument(f"--{name.replace('-ms', '')}-down{'-ms' if name.endswith('-ms') else ''}", type=typ,
                       metavar="V", dest=f"{name.replace('-', '_')}_down", help="  vehicle -> client only")
    g.add_argument("--outage", type=outage, action="append", metavar="T:DUR",
                   help="from T for DUR seconds every datagram is dropped, both directions (repeatable)")
    g = ap.add_argument_group("vehicle faults (vehicle time)")
    g.add_argument("--sensor-noise", type=sensor_noise, metavar="POS,VEL,ATT,GYRO",
                   help="std devs from boot: position [m], velocity [m/s], attitude [rad], gyro [rad/s]")
    g.add_argument("--gyro-bias", type=gyro_bias, metavar="X,Y,Z", help="constant gyro bias [rad/s]")
    g.add_argument("--wind", type=wind, action="append", metavar="[T:]N,E,D[:STD[:TAU]]",
                   help="from time T (default 0) the wind is N,E,D m/s plus gusts of STD m/s, correlation TAU s")
    g.add_argument("--payload-drop", type=payload_drop, action="append", metavar="T:KG",
                   help="at T the mass becomes KG")
    g.add_argument("--motor-loss", type=motor_loss, action="append", metavar="T:I:EFF",
                   help="at T motor I (1-4, PX4 numbering) keeps efficiency EFF (0-1)")
    g.add_argument("--battery-sag", type=battery_sag, action="append", metavar="T:VOLTS",
                   help="at T the battery voltage drops by VOLTS (needs the personality's battery model)")
    g = ap.add_argument_group("output")
    g.add_argument("--log", metavar="FILE.tlog", help="write every frame sent and received to a .tlog")
    g.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: every rejection)")
    g.add_argument("-q", "--quiet", action="store_true", help="warnings and errors only")
    return ap


def _link_faults(a) -> LinkFaults:
    def spec(d):
        kw = {}
        for name, field in (("loss", "loss"), ("latency_ms", "latency_ms"), ("jitter_ms", "jitter_ms"),
                            ("duplicate", "duplicate"), ("reorder", "reorder"), ("corrupt", "corrupt")):
            v = getattr(a, f"{name}_{d}")
            if v is None:
                v = getattr(a, name)
            if v is not None:
                kw[field] = v
        if a.outage:
            kw["outages"] = tuple(a.outage)
        return LinkFaultSpec(**kw)
    return LinkFaults(up=spec("up"), down=spec("down"))


def config_from_args(a, ap: argparse.ArgumentParser):
    from flightdata.config import ConfigError
    from sitl_mock.plant import SensorNoise
    from sitl_mock.server import ServerConfig, resolve_config_path
    from sitl_mock.params import load_vehicle
    from sitl_mock.estimator import EstimatorModel

    try:
        vehicle = load_vehicle(resolve_config_path(a.config))
    except FileNotFoundError as e:
        ap.error(f"argument --config: {e}")
    except ConfigError as e:
        ap.error(f"argument --config: {e}")
    noise = None
    if a.sensor_noise is not None or a.gyro_bias is not None:
        pos, vel, att, gyr = a.sensor_noise or (0.0, 0.0, 0.0, 0.0)
        noise = SensorNoise(pos, vel, att, gyr, a.gyro_bias or (0.0, 0.0, 0.0), seed=a.seed)
    events = [*(a.wind or []), *(a.payload_drop or []), *(a.motor_loss or []), *(a.battery_sag or [])]
    if a.motor_loss and vehicle.motors is None:
        ap.error(f"argument --motor-loss: vehicle {vehicle.name} has no motors (ideal plant)")
    return ServerConfig(
        vehicle=vehicle, personality=a.personality, instance=a.instance, links=a.link, speed=a.speed,
        lockstep=a.lockstep, lockstep_timeout_s=a.lockstep_timeout, lockstep_period_s=a.lockstep_period,
        seed=a.seed, link_faults=_link_faults(a), vehicle_faults=VehicleFaults(noise, tuple(events)),
        log_path=a.log, params=dict(a.param or []), home=a.home, duration_s=a.duration,
        estimator=EstimatorModel.ideal() if a.estimator == "ideal" else EstimatorModel.measured(
            a.personality, vehicle.estimator, boot_s=a.boot_s))


def main(argv=None) -> int:
    """The sitl-mock command.  Ctrl-C / SIGTERM are honoured at every moment: before the server runs (argument
    checks, loading) Ctrl-C exits 130 at once; from then on MockServer.run handles both."""
    try:
        return _main(argv)
    except KeyboardInterrupt:
        return 130


def _main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    level = logging.WARNING if a.quiet else (logging.DEBUG if a.verbose >= 2 else logging.INFO)
    logging.basicConfig(level=level, stream=sys.stderr, format="sitl-mock: %(message)s")
    cfg = config_from_args(a, ap)
    from sitl_mock.server import MockServer
    try:
        server = MockServer(cfg)
    except ValueError as e:  # e.g. an unknown or out-of-range --param, a bad --link
        names = [n for n, _ in (a.param or []) if n in str(e)]
        ap.error(f"argument --param {names[0]}: {e}" if names else str(e))
    try:
        return server.run()
    except OSError as e:
        print(f"sitl-mock: error: {e}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
