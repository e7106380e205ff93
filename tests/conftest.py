"""Shared fixtures: the devices (see ``devices.py``), headless matplotlib, Chromium.

Marks (registered in ``pyproject.toml``): ``slow`` for tests of more than about
5 s, ``browser`` for tests that drive Chromium. ``python -m pytest`` runs them
all; ``-m "not slow and not browser"`` gives a quick run.
"""
from __future__ import annotations

import sys

import matplotlib
import pytest

# Before any test imports pyplot: no window. Not through MPLBACKEND: the
# notebook kernels of test_notebooks.py inherit the environment, and ipykernel
# picks its inline backend only when MPLBACKEND is unset.
matplotlib.use("Agg")

import devices  # noqa: E402  (tests/devices.py, on pytest's pythonpath)


@pytest.fixture(autouse=True)
def _close_figures():
    """Close every figure a test left open (only if the test used pyplot)."""
    yield
    plt = sys.modules.get("matplotlib.pyplot")
    if plt is not None:
        plt.close("all")


@pytest.fixture(scope="session")
def bench_spec():
    """The embedded default spec: the paper's bench (``analyses/rossa2013.toml``)."""
    return devices.BENCH_SPEC


@pytest.fixture(scope="session")
def bench():
    """The bench's Device (its motor, brake and encoder: ``bench_spec.motor`` etc.)."""
    return devices.BENCH


@pytest.fixture(scope="session")
def desktop_spec():
    """``analyses/desktop1khz.toml``: 1 kHz, one sample of delay, motor only."""
    return devices.DESKTOP_SPEC


@pytest.fixture
def small_device_file(tmp_path):
    """A device-only spec file (no actuators, no study) unlike the bench."""
    path = tmp_path / "dev.toml"
    path.write_text(devices.SMALL_DEVICE_TOML)
    return path


@pytest.fixture(scope="module")
def chromium():
    """One headless Chromium per test module (``tests/browser.py``)."""
    import browser

    with browser.launch_browser() as b:
        yield b
