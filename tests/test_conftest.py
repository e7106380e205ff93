"""The shared test setup (conftest.py, devices.py): devices read from the spec files, headless matplotlib."""
from __future__ import annotations

import matplotlib

import devices
from stabkit.spec import load_spec


def test_bench_is_the_analyses_file():
    """The embedded default every test reads is the bench of analyses/rossa2013.toml."""
    s = load_spec(devices.ANALYSES / "rossa2013.toml")
    assert (devices.BENCH, devices.MOTOR, devices.BRAKE, devices.ENCODER) == (s.device, s.motor, s.brake, s.encoder)


def test_fixtures_are_the_module_values(bench_spec, bench, desktop_spec):
    assert bench_spec is devices.BENCH_SPEC and bench is bench_spec.device is devices.BENCH
    assert (devices.MOTOR, devices.BRAKE, devices.ENCODER) == (bench_spec.motor, bench_spec.brake, bench_spec.encoder)
    assert desktop_spec is devices.DESKTOP_SPEC


def test_other_devices_are_unlike_the_bench(desktop_spec, small_device_file):
    d = desktop_spec.device
    assert d.T != devices.BENCH.T and d.delay == 1 and d.coulomb > 0 and desktop_spec.brake is None
    small = load_spec(small_device_file)
    assert small.device not in (devices.BENCH, d)
    assert small.motor is None and small.brake is None and small.encoder is None and not small.scenarios


def test_matplotlib_is_headless():
    assert matplotlib.get_backend().lower() == "agg"


def test_a_test_that_leaves_a_figure_open():
    import matplotlib.pyplot as plt

    plt.figure()
    assert plt.get_fignums()


def test_the_next_test_starts_with_no_figure():
    """Runs after the one above (pytest keeps file order): conftest closed its figure."""
    import matplotlib.pyplot as plt

    assert plt.get_fignums() == []
