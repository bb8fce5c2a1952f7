"""Results of a campaign, one JSON line per finished run (``results.jsonl`` in the campaign folder).

A line is written (and flushed to the disk) as soon as a run finishes, so an interrupted campaign loses at most
the runs in flight; a line cut short by a kill is ignored when reading.  A run is found by its task id (a hash
of its task, offboard/campaign/build.py), so the folder can be shared by campaigns that overlap.
"""

from __future__ import annotations

import json
import os
from pathlib import Path


class ResultStore:
    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.path = self.folder / "results.jsonl"
        self._fh = None
        self.bad_lines = 0

    def load(self) -> dict[str, dict]:
        """Every complete record by task id (the first one wins; a truncated or garbled line is skipped)."""
        out: dict[str, dict] = {}
        self.bad_lines = 0
        if not self.path.exists():
            return out
        with self.path.open("r", encoding="utf-8") as fh:
            for line in fh:
                if not line.endswith("\n"):
                    self.bad_lines += 1  # the last line of a killed campaign
                    continue
                try:
                    rec = json.loads(line)
                except ValueError:
                    self.bad_lines += 1
                    continue
                if isinstance(rec, dict) and "id" in rec:
                    out.setdefault(rec["id"], rec)
        return out

    def append(self, rec: dict) -> None:
        if self._fh is None:
            self.folder.mkdir(parents=True, exist_ok=True)
            clean = not self.path.exists() or self.path.stat().st_size == 0 or self.path.read_bytes()[-1:] == b"\n"
            self._fh = self.path.open("a", encoding="utf-8")
            if not clean:
                self._fh.write("\n")  # end a line a kill cut short, so the next record stands on its own
        self._fh.write(json.dumps(rec, sort_keys=True) + "\n")
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None:
            self._fh.close()
            self._fh = None

    def __enter__(self) -> "ResultStore":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = ["ResultStore"]
