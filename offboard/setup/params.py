"""Which parameters ``offboard setup`` reads from each autopilot, with their units and stock values.

Pure data: the I/O that reads them is :mod:`offboard.setup.read`, the rules that use them
:mod:`offboard.setup.rules`.  A parameter the autopilot does not have (older or newer firmware) takes the
stock value listed here, and the setup says so ("assumed").
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamSpec:
    """name: the autopilot's parameter; unit: as the autopilot stores it; stock: its stock value (used, and
    reported as assumed, when the autopilot does not answer); meaning: one line for the user."""

    name: str
    unit: str
    stock: float
    meaning: str


PX4_PARAMS = (
    ParamSpec("MPC_THR_HOVER", "norm", 0.5, "collective thrust that hovers the vehicle"),
    ParamSpec("THR_MDL_FAC", "", 0.0, "motor thrust model PX4 linearizes with (0 linear, 1 quadratic)"),
    ParamSpec("MPC_THR_MIN", "norm", 0.12, "minimum collective thrust in flight"),
    ParamSpec("MPC_THR_MAX", "norm", 1.0, "maximum collective thrust"),
    ParamSpec("MPC_TILTMAX_AIR", "deg", 45.0, "maximum tilt in flight"),
    ParamSpec("MC_ROLLRATE_MAX", "deg/s", 220.0, "maximum roll rate"),
    ParamSpec("MC_PITCHRATE_MAX", "deg/s", 220.0, "maximum pitch rate"),
    ParamSpec("MC_YAWRATE_MAX", "deg/s", 200.0, "maximum yaw rate"),
    ParamSpec("MC_ROLL_P", "1/s", 6.5, "PX4's own roll attitude bandwidth"),
    ParamSpec("MC_PITCH_P", "1/s", 6.5, "PX4's own pitch attitude bandwidth"),
    ParamSpec("MC_YAW_P", "1/s", 2.8, "PX4's own yaw attitude bandwidth"),
    ParamSpec("MC_ROLLRATE_P", "norm/(rad/s)", 0.15, "roll rate loop P"),
    ParamSpec("MC_ROLLRATE_I", "norm/rad", 0.2, "roll rate loop I"),
    ParamSpec("MC_ROLLRATE_D", "norm/(rad/s^2)", 0.003, "roll rate loop D"),
    ParamSpec("MC_ROLLRATE_FF", "norm/(rad/s)", 0.0, "roll rate loop feed-forward"),
    ParamSpec("MC_ROLLRATE_K", "", 1.0, "roll rate loop global gain"),
    ParamSpec("MC_PITCHRATE_P", "norm/(rad/s)", 0.15, "pitch rate loop P"),
    ParamSpec("MC_PITCHRATE_I", "norm/rad", 0.2, "pitch rate loop I"),
    ParamSpec("MC_PITCHRATE_D", "norm/(rad/s^2)", 0.003, "pitch rate loop D"),
    ParamSpec("MC_PITCHRATE_FF", "norm/(rad/s)", 0.0, "pitch rate loop feed-forward"),
    ParamSpec("MC_PITCHRATE_K", "", 1.0, "pitch rate loop global gain"),
    ParamSpec("MC_YAWRATE_P", "norm/(rad/s)", 0.2, "yaw rate loop P"),
    ParamSpec("MC_YAWRATE_I", "norm/rad", 0.1, "yaw rate loop I"),
    ParamSpec("MC_YAWRATE_D", "norm/(rad/s^2)", 0.0, "yaw rate loop D"),
    ParamSpec("MC_YAWRATE_FF", "norm/(rad/s)", 0.0, "yaw rate loop feed-forward"),
    ParamSpec("MC_YAWRATE_K", "", 1.0, "yaw rate loop global gain"),
    ParamSpec("MC_RR_INT_LIM", "norm", 0.3, "roll rate integrator limit"),
    ParamSpec("MC_PR_INT_LIM", "norm", 0.3, "pitch rate integrator limit"),
    ParamSpec("MC_YR_INT_LIM", "norm", 0.3, "yaw rate integrator limit"),
    ParamSpec("CA_ROTOR0_KM", "m", 0.05, "rotor reaction-torque to thrust ratio (yaw authority)"),
    ParamSpec("IMU_GYRO_RATEMAX", "Hz", 400.0, "rate loop rate"),
    ParamSpec("IMU_GYRO_CUTOFF", "Hz", 40.0, "gyro low-pass of the rate loop"),
    ParamSpec("IMU_DGYRO_CUTOFF", "Hz", 30.0, "low-pass of the D term"),
)

ARDUPILOT_PARAMS = (
    ParamSpec("MOT_THST_HOVER", "norm", 0.35, "throttle that hovers the vehicle (learned in flight)"),
    ParamSpec("MOT_THST_EXPO", "", 0.65, "motor thrust curve ArduPilot linearizes with"),
    ParamSpec("ANGLE_MAX", "cdeg", 3000.0, "maximum lean angle"),
    ParamSpec("ATC_RATE_R_MAX", "deg/s", 0.0, "maximum roll rate (0: none)"),
    ParamSpec("ATC_RATE_P_MAX", "deg/s", 0.0, "maximum pitch rate (0: none)"),
    ParamSpec("ATC_RATE_Y_MAX", "deg/s", 0.0, "maximum yaw rate (0: none)"),
    ParamSpec("ACRO_RP_RATE", "deg/s", 360.0, "roll/pitch rate at full stick (the rate limit when ATC_RATE_*_MAX is 0)"),
    ParamSpec("ACRO_Y_RATE", "deg/s", 202.5, "yaw rate at full stick (the rate limit when ATC_RATE_Y_MAX is 0)"),
    ParamSpec("ATC_ACCEL_R_MAX", "cdeg/s^2", 110000.0, "roll acceleration limit of the rate-target shaping"),
    ParamSpec("ATC_ACCEL_P_MAX", "cdeg/s^2", 110000.0, "pitch acceleration limit of the rate-target shaping"),
    ParamSpec("ATC_ACCEL_Y_MAX", "cdeg/s^2", 27000.0, "yaw acceleration limit of the rate-target shaping"),
    ParamSpec("ATC_ANG_RLL_P", "1/s", 4.5, "ArduPilot's own roll attitude bandwidth"),
    ParamSpec("ATC_ANG_PIT_P", "1/s", 4.5, "ArduPilot's own pitch attitude bandwidth"),
    ParamSpec("ATC_ANG_YAW_P", "1/s", 4.5, "ArduPilot's own yaw attitude bandwidth"),
    ParamSpec("ATC_RAT_RLL_P", "norm/(rad/s)", 0.135, "roll rate loop P"),
    ParamSpec("ATC_RAT_RLL_I", "norm/rad", 0.135, "roll rate loop I"),
    ParamSpec("ATC_RAT_RLL_D", "norm/(rad/s^2)", 0.0036, "roll rate loop D"),
    ParamSpec("ATC_RAT_RLL_FF", "norm/(rad/s)", 0.0, "roll rate loop feed-forward"),
    ParamSpec("ATC_RAT_PIT_P", "norm/(rad/s)", 0.135, "pitch rate loop P"),
    ParamSpec("ATC_RAT_PIT_I", "norm/rad", 0.135, "pitch rate loop I"),
    ParamSpec("ATC_RAT_PIT_D", "norm/(rad/s^2)", 0.0036, "pitch rate loop D"),
    ParamSpec("ATC_RAT_PIT_FF", "norm/(rad/s)", 0.0, "pitch rate loop feed-forward"),
    ParamSpec("ATC_RAT_YAW_P", "norm/(rad/s)", 0.18, "yaw rate loop P"),
    ParamSpec("ATC_RAT_YAW_I", "norm/rad", 0.018, "yaw rate loop I"),
    ParamSpec("ATC_RAT_YAW_D", "norm/(rad/s^2)", 0.0, "yaw rate loop D"),
    ParamSpec("ATC_RAT_YAW_FF", "norm/(rad/s)", 0.0, "yaw rate loop feed-forward"),
    ParamSpec("ATC_RAT_RLL_IMAX", "norm", 0.5, "roll rate integrator limit"),
    ParamSpec("ATC_RAT_PIT_IMAX", "norm", 0.5, "pitch rate integrator limit"),
    ParamSpec("ATC_RAT_YAW_IMAX", "norm", 0.5, "yaw rate integrator limit"),
    ParamSpec("SCHED_LOOP_RATE", "Hz", 400.0, "main (rate) loop rate"),
    ParamSpec("INS_GYRO_FILTER", "Hz", 20.0, "gyro low-pass"),
    ParamSpec("ATC_RAT_RLL_FLTD", "Hz", 20.0, "low-pass of the D term"),
)

PARAM_SETS = {"px4": PX4_PARAMS, "ardupilot": ARDUPILOT_PARAMS}

def specs(autopilot: str) -> tuple[ParamSpec, ...]:
    try:
        return PARAM_SETS[autopilot]
    except KeyError:
        raise ValueError(f"no parameter set for autopilot {autopilot!r} (choose from: {', '.join(PARAM_SETS)})") \
            from None


__all__ = ["ParamSpec", "PX4_PARAMS", "ARDUPILOT_PARAMS", "PARAM_SETS", "specs"]
