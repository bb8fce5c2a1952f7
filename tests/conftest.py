"""Shared test setup: numba compiles on first call, so hypothesis must not time examples."""

from hypothesis import settings

settings.register_profile("offboard", deadline=None, max_examples=100)
settings.load_profile("offboard")
