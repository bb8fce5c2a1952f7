"""The .tlog writer lives in the neutral package :mod:`flightdata.tlog` (the app logs its links with it too)."""

from flightdata.tlog import TlogWriter, read_tlog

__all__ = ["TlogWriter", "read_tlog"]
