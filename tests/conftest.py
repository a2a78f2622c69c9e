"""Shared pytest configuration: the hypothesis profiles (derandomised "ci" by default)."""

import os

from hypothesis import settings

settings.register_profile("ci", derandomize=True, deadline=None, max_examples=60, print_blob=True)
settings.register_profile("dev", deadline=None, max_examples=300, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


import pytest  # noqa: E402


@pytest.fixture(scope="session")
def seed_solution():
    """seed-k4 solved once per test session with default settings (used by the slow tests)."""
    from tests.helpers import seed_k4
    from tpc.pipeline import solve

    return solve(seed_k4())
