"""The interactive Z-width explorer, driven as a user would: slider values, the button.

The drawn curves are checked against facts computed independently: the
closed-loop poles of python-control's own ZOH discretisation, paper eq. (1)
``K T/2 + |B| <= b`` (Colgate & Schenkel 1997) and ``-1/K`` for a pure spring.
"""
from __future__ import annotations

import math

import control
import numpy as np
import pytest

pytest.importorskip("ipywidgets")

from stabkit.errors import InputError  # noqa: E402
from stabkit.explore import ZWidthExplorer  # noqa: E402
from stabkit.spec import load_spec  # noqa: E402

BENCH = load_spec()
J, b = BENCH.device.J, BENCH.device.b


def control_K_max(J: float, b: float, T: float, B: float, d: int) -> float:
    """Largest K with every pole of python-control's sampled wall loop inside the unit circle (bisection)."""
    P = control.c2d(control.tf([1.0], [J, b, 0.0]), T, method="zoh")
    z = control.tf([1.0, 0.0], [1.0], T)

    def stable(K: float) -> bool:
        H = (K + B / T - (B / T) / z) / z**d
        return bool(np.max(np.abs(control.feedback(H * P, 1).poles())) < 1.0)

    lo, hi = 0.0, 1.0
    while stable(hi):
        lo, hi = hi, 2 * hi
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def line(ax, label: str):
    found = [ln for ln in ax.get_lines() if ln.get_label().startswith(label)]
    assert found, f"no line {label!r} in {[ln.get_label() for ln in ax.get_lines()]}"
    return found[0]


@pytest.fixture
def explorer():
    return ZWidthExplorer(BENCH, duration=0.3, sim_options={"engine": "numpy"})


def test_sliders_redraw_the_stability_boundary_as_python_control_finds_it(explorer):
    plane = explorer.axes["plane"]
    before = np.array(line(plane, "exact stability boundary").get_ydata(), float)
    explorer.sliders["T"].value = 5e-4
    explorer.sliders["delay"].value = 1
    drawn = line(plane, "exact stability boundary")
    x, y = np.asarray(drawn.get_xdata(), float), np.asarray(drawn.get_ydata(), float)
    assert not np.allclose(y, before[: y.size])
    assert x[0] < 0 < x[-1]
    # the drawn boundary at B = 0 and at B = b, against the poles of python-control's loop
    for B in (0.0, b):
        assert np.interp(B, x, y) == pytest.approx(control_K_max(J, b, 5e-4, B, 1), rel=2e-3)
    assert explorer.state.numbers()["stable_K_max"] == pytest.approx(control_K_max(J, b, 5e-4, 0.0, 1), rel=1e-6)
    # the K slider follows the new limit: up to 3x it
    assert explorer.sliders["K"].max == pytest.approx(3 * control_K_max(J, b, 5e-4, 0.0, 1), rel=1e-6)


def test_passivity_boundary_and_readout_follow_paper_eq1(explorer):
    explorer.sliders["b"].value = 4e-3
    explorer.sliders["B_brake"].value = 2e-3  # the brake as damper adds to b (paper sec. 2)
    b_tot, T = 6e-3, BENCH.device.T
    drawn = line(explorer.axes["plane"], "passivity boundary")
    x, y = np.asarray(drawn.get_xdata(), float), np.asarray(drawn.get_ydata(), float)
    eq1 = 2 * (b_tot - np.abs(x)) / T
    ok = eq1 >= 0
    assert ok.sum() > 10
    np.testing.assert_allclose(y[ok], eq1[ok], rtol=1e-9, atol=1e-9)
    explorer.sliders["B"].value = 1e-3
    n = explorer.state.numbers()
    assert n["passive_K_max"] == pytest.approx(2 * (b_tot - 1e-3) / T, rel=1e-9)
    assert n["binding_K_max"] == pytest.approx(min(n["passive_K_max"], n["stable_K_max"]))
    assert f"{n['passive_K_max']:.4g}" in explorer.readout.value
    assert "N m/rad" in explorer.readout.value and "dB" in explorer.readout.value


def test_zwidth_and_nyquist_panels_move_with_T_and_K(explorer):
    zw = explorer.axes["zwidth"]
    explorer.update(T=1e-3, K=3.0, B=0.0)
    # the motor's edge at low frequency is the passive spring 2b/T (paper eq. 1), unsaturated at 5 mrad
    assert line(zw, "motor").get_ydata()[0] == pytest.approx(2 * b / 1e-3, rel=0.01)
    explorer.sliders["T"].value = 2e-4
    assert line(zw, "motor").get_ydata()[0] == pytest.approx(2 * b / 2e-4, rel=0.01)
    # a pure spring's locus -1/H is the point -1/K
    explorer.sliders["K"].value = 7.5
    pt = line(explorer.axes["regions"], "locus")
    assert pt.get_xdata()[0] == pytest.approx(-1 / 7.5) and pt.get_ydata()[0] == pytest.approx(0.0, abs=1e-12)
    # the chosen K's poles: 7.5 is inside the stability limit, so inside the unit circle
    poles = line(explorer.axes["poles"], "poles at the chosen K")
    assert np.max(np.hypot(poles.get_xdata(), poles.get_ydata())) < 1.0


def test_every_panel_has_units_and_legends_off_the_data(explorer):
    explorer.update(delay=1, K=20.0)
    fig = explorer.figure
    fig.canvas.draw()
    for name, ax in explorer.axes.items():
        if name != "poles":  # the z-plane is dimensionless
            assert "[" in ax.get_xlabel() and "[" in ax.get_ylabel(), name
        leg = ax.get_legend()
        assert leg is not None, name
        assert not leg.get_window_extent().overlaps(ax.get_window_extent()), name


def test_button_simulates_the_chosen_point(explorer):
    q = BENCH.encoder.resolution
    explorer.update(K=10.0, B=5e-3)  # well inside both limits: settles
    assert explorer.sim is None
    explorer.button.click()
    sim = explorer.sim
    assert sim is not None and sim.params["K"] == 10.0
    m = sim.member(0)
    assert np.all(np.isfinite(m["theta"])) and np.all(np.isfinite(m["W_motor"]))
    assert m["theta"][0] == pytest.approx(explorer.release)
    assert float(sim.tail_ptp) <= 3 * q
    theta = line(explorer.sim_axes["theta"], "angle")
    np.testing.assert_allclose(theta.get_ydata(), m["theta"])
    assert "did not diverge" in explorer.status.value
    # beyond the stability limit the saturated motor keeps a large oscillation
    explorer.update(K=60.0, B=0.0)
    assert not explorer.state.stable  # K_max = 25 N m/rad at B = 0
    explorer.button.click()
    assert float(explorer.sim.tail_ptp) > 5 * q
    assert explorer.sim.params["K"] == explorer.params["K"]


def test_update_names_bad_parameters(explorer):
    with pytest.raises(InputError, match="K"):
        explorer.update(K=1e6)
    with pytest.raises(InputError, match="tau"):
        explorer.update(tau=1.0)
    with pytest.raises(InputError, match="T"):
        explorer.update(T=1.0)
    assert math.isfinite(explorer.update(T=1e-4).numbers()["stable_K_max"])
