"""Pure data shared by the app (``offboard``) and the bundled vehicle (``sitl_mock``), owned by neither.

* :mod:`flightdata.config` -- the YAML reader whose errors name the file and the field;
* :mod:`flightdata.state` -- :class:`VehicleState` (NED / FRD, quaternion [x, y, z, w]);
* :mod:`flightdata.airframe` -- the description of a quadrotor airframe (mass, inertia, motors, rate loop);
* :mod:`flightdata.tlog` -- the .tlog file format (timestamped raw MAVLink frames).

It imports neither ``offboard`` nor ``sitl_mock`` (tests/unit/test_layering.py).
"""
