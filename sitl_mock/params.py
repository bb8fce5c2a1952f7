"""The true vehicle the mock simulates: the data types live in the neutral package :mod:`flightdata.airframe`
(the app's scenario files carry a vehicle too); re-exported here for the mock's modules."""

from flightdata.airframe import (ConfigError, MotorParams, RateLoopParams, VehicleParams, load_vehicle,
                                 vehicle_from_section)

__all__ = ["MotorParams", "RateLoopParams", "VehicleParams", "load_vehicle", "vehicle_from_section", "ConfigError"]
