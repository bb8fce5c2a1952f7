"""Reading YAML configuration with errors that name the file and the field.

The reader lives in the neutral package :mod:`flightdata.config` (the bundled vehicle reads its vehicle files
with it too); re-exported here so ``offboard.config`` stays the app's API.
"""

from flightdata.config import ConfigError, Section, load_yaml, read_text, resolve_include

__all__ = ["ConfigError", "Section", "load_yaml", "read_text", "resolve_include"]
