"""The baseline a user would pick instead of the ASMC: the autopilot's own position controller.

``offboard fly --controller px4`` (PX4 OFFBOARD, its multicopter position controller) and ``--controller
ardupilot`` (ArduCopter GUIDED, its position controller) fly the *same plan* through the same flight sequence
(take control, arm, take-off, mission, hand back), are logged to the same controller.csv and scored by the same
metrics.  What changes is only what leaves at each step: instead of body rates + thrust, the plan's sample
(position, velocity, acceleration, yaw, yaw rate) as SET_POSITION_TARGET_LOCAL_NED
(offboard/link/position_target.py), and the autopilot closes every loop.

This class keeps the :class:`~offboard.control.base.Controller` shape so the control loop drives it unchanged:
``update`` records what was commanded (the reference, the position error against it) and returns no rates;
``sends_position_target`` tells the loop to send ``target`` instead.  Nothing is estimated: m_hat / I_hat are
the nominal values, the thrust column is the nominal hover thrust (the autopilot's own is not observable here),
every saturation flag is 0 (its limits act inside the autopilot).
"""

from __future__ import annotations

import numpy as np

from offboard.config import ConfigError
from offboard.control.base import (REC_E, REC_IHAT, REC_LEN, REC_LYAPUNOV, REC_MHAT, REC_QD, REC_THRUST, Command,
                                   Controller, ControllerSetup)
from offboard.state import Reference, VehicleState


class AutopilotPosition(Controller):
    """See the module docstring.  autopilot: the profile name this baseline needs ("px4" / "ardupilot");
    takeoff_command: whether the autopilot must be sent MAV_CMD_NAV_TAKEOFF before position targets fly it
    off the ground (ArduCopter GUIDED keeps a landed vehicle on the ground under position targets)."""

    name = "autopilot"
    autopilot = ""
    takeoff_command = False
    sends_position_target = True

    def __init__(self, setup: ControllerSetup, gains=None):
        super().__init__(setup, None)
        if gains is not None and len(getattr(gains, "data", {}) or {}):
            raise ConfigError(f"--controller {self.name}: the autopilot's own controller takes no gains here "
                              "(tune it on the autopilot)")
        self.m_hat = setup.nominal_mass_kg
        self.target: Reference | None = None
        self._rec = np.zeros(REC_LEN)

    def reset(self, state: VehicleState) -> None:
        self.target = None

    def update(self, t: float, state: VehicleState, ref: Reference) -> Command:
        rec = np.zeros(REC_LEN)
        rec[REC_THRUST] = self.setup.nominal_mass_kg * self.setup.gravity_m_s2
        rec[REC_QD] = (0.0, 0.0, 0.0, 1.0)
        rec[REC_E] = state.p - ref.p
        rec[REC_MHAT] = self.setup.nominal_mass_kg
        rec[REC_IHAT] = self.setup.nominal_inertia_kg_m2
        rec[REC_LYAPUNOV] = np.nan
        self.target = ref
        return Command(t, rec, False)


class PX4Position(AutopilotPosition):
    name = "px4"
    autopilot = "px4"


class ArduPilotPosition(AutopilotPosition):
    name = "ardupilot"
    autopilot = "ardupilot"
    takeoff_command = True


BASELINES = {"px4": PX4Position, "ardupilot": ArduPilotPosition}


def make_baseline(name: str, setup: ControllerSetup) -> AutopilotPosition:
    if name not in BASELINES:
        raise ConfigError(f"unknown autopilot baseline {name!r} (choose from: {', '.join(BASELINES)})")
    return BASELINES[name](setup)


__all__ = ["AutopilotPosition", "PX4Position", "ArduPilotPosition", "BASELINES", "make_baseline"]
