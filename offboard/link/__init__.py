"""The MAVLink boundary: the only place that knows MAVLink field order, w-first quaternions, normalized thrust."""
