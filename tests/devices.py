"""The devices the tests run on, read from the repository's spec files.

Importable as ``from devices import BENCH`` because ``pyproject.toml`` puts
``tests/`` on pytest's ``pythonpath``. Module-level values are for tests that
need them at import time (``@pytest.mark.parametrize``, module constants); the
fixtures in ``conftest.py`` hand out the same objects.

* ``BENCH_SPEC``: the embedded default spec, the paper's bench
  (``analyses/rossa2013.toml``, shipped as ``stabkit/data/rossa2013.toml``).
* ``DESKTOP_SPEC``: ``analyses/desktop1khz.toml``, a 1 kHz linear axis with one
  sample of delay and no brake, deliberately unlike the bench.
* ``SMALL_DEVICE_TOML``: a device-only spec text unlike both (heavier, more
  damped and slower than the bench), for CLI runs on a spec file of one's own.

The values themselves are checked against the paper by ``test_spec_loader.py``;
everything else takes them from here instead of repeating them.
"""
from __future__ import annotations

from pathlib import Path

from stabkit.spec import load_default, load_spec

ROOT = Path(__file__).resolve().parents[1]
ANALYSES = ROOT / "analyses"

BENCH_SPEC = load_default()
BENCH = BENCH_SPEC.device
MOTOR = BENCH_SPEC.motor
BRAKE = BENCH_SPEC.brake
ENCODER = BENCH_SPEC.encoder

DESKTOP_SPEC = load_spec(ANALYSES / "desktop1khz.toml")
DESKTOP = DESKTOP_SPEC.device

SMALL_DEVICE_TOML = "[device]\nJ = 2e-4\nb = 4e-3\nT = 5e-4\n"
