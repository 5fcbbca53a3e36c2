"""Shared fixtures of the DEM tests."""

from __future__ import annotations

import numba
import pytest


@pytest.fixture(scope="module")
def one_numba_thread():
    """Run a module's small simulations on one Numba thread (tiny kernels gain nothing from two,
    and a second process on the other core would slow them down), then restore the count."""
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    yield
    numba.set_num_threads(previous)
