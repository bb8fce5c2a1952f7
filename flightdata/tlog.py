"""A .tlog writer: every MAVLink frame the mock sends and receives, in the format QGroundControl/MAVProxy use.

Each record is an 8-byte big-endian unsigned timestamp in microseconds since the UNIX epoch followed by one
raw MAVLink frame (v1 or v2, as on the wire).  Such files read back with ``mavutil.mavlink_connection(path)``
and pymavlink's ``mavlogdump.py``.

The server stamps records with ``boot_unix_s + vehicle_time``: in real time that is the wall clock, with
``--speed`` or ``--lockstep`` the time axis of the log is the vehicle's (consistent with the frames'
``time_boot_ms``), so a lockstep log is reproducible.
"""

from __future__ import annotations

import struct
import threading
from pathlib import Path

_TS = struct.Struct(">Q")


class TlogWriter:
    """Append frames to a .tlog file.  Thread-safe; ``close()`` (or ``with``) flushes."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.parent and not self.path.parent.exists():
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._f = open(self.path, "wb", buffering=1 << 16)
        self._lock = threading.Lock()
        self.records = 0

    def write(self, frame: bytes, t_unix_s: float) -> None:
        """One raw frame with its UNIX time [s]."""
        us = max(0, int(round(t_unix_s * 1e6)))
        with self._lock:
            if self._f.closed:
                return
            self._f.write(_TS.pack(us))
            self._f.write(frame)
            self.records += 1

    def flush(self) -> None:
        with self._lock:
            if not self._f.closed:
                self._f.flush()

    def close(self) -> None:
        with self._lock:
            if not self._f.closed:
                self._f.close()

    def __enter__(self) -> "TlogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def read_tlog(path: str | Path) -> list[tuple[float, bytes]]:
    """(UNIX time [s], frame) records of a .tlog written by :class:`TlogWriter` (frames are self-delimiting)."""
    data = Path(path).read_bytes()
    out = []
    i = 0
    n = len(data)
    while i + 8 < n:
        (us,) = _TS.unpack_from(data, i)
        i += 8
        stx = data[i]
        if stx == 0xFD:
            if i + 3 > n:
                break
            length = 12 + data[i + 1] + (13 if data[i + 2] & 0x01 else 0)
        elif stx == 0xFE:
            length = 8 + data[i + 1]
        else:
            raise ValueError(f"{path}: no MAVLink frame at byte {i}")
        out.append((us * 1e-6, data[i:i + length]))
        i += length
    return out


__all__ = ["TlogWriter", "read_tlog"]
