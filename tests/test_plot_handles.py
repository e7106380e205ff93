"""Every ``.plot()``: ``ax=None`` makes a figure, ``**kwargs`` style the main curve, a PlotHandle comes back.

The results are computed on a device unlike the bench (2 kHz, d = 1, a 1024-count encoder), and each
plot is drawn twice: with defaults on a new figure, and on given axes with a style that must reach
the artists the handle names (and no other line of the axes).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from stabkit.analysis import (brake_damping, colgate_schenkel, nyquist_regions, quantization_bound,  # noqa: E402
                              stability_boundary, stability_region)
from stabkit.analysis.limit_cycles import predict_limit_cycles, wall_loop  # noqa: E402
from stabkit.analysis.transfer import wall_tf  # noqa: E402
from stabkit.analysis.zwidth import zwidth  # noqa: E402
from stabkit.models import Brake, Device, Encoder, Motor  # noqa: E402
from stabkit.models.controllers import MotorOnly  # noqa: E402
from stabkit.models.environment import SpringDamperWall  # noqa: E402
from stabkit.models.operator import NoOperator  # noqa: E402
from stabkit.plotting import PlotHandle, merged  # noqa: E402
from stabkit.simulation import simulate  # noqa: E402

J, b, T, d = 4e-5, 1e-3, 5e-4, 1
DEV = Device(J=J, b=b, T=T, delay=d)


def _results():
    wall = wall_tf(2.0, 0.0, T, d)
    sim = simulate(DEV, Motor(0.2), None, Encoder(1024), NoOperator(theta0=0.01), SpringDamperWall(K=2.0),
                   MotorOnly(), 0.05)
    return {
        "boundary": stability_boundary(J, b, T, delay=d),
        "region": stability_region(J, b, T, np.linspace(0, 2e-3, 9), delay=d),
        "passivity": colgate_schenkel(wall, T, b=b),
        "regions": nyquist_regions(J, b, T, wall),
        "quantization": quantization_bound(b, T, coulomb=0.01, counts_per_rev=1024),
        "brake_damping": brake_damping(3.0, b, T, B_brake=1e-3),
        "zwidth": zwidth(DEV, Motor(0.2), Brake(0.5)),
        "limit_cycles": predict_limit_cycles(wall_loop(J, b, T, 5.0, 0.0, d), "saturation", T, params={"limit": 0.2}),
        "simulation": sim,
    }


RESULTS = _results()


@pytest.mark.parametrize("name", sorted(RESULTS))
def test_plot_makes_axes_styles_the_main_curve_and_returns_a_handle(name):
    r = RESULTS[name]
    h = r.plot()
    assert isinstance(h, PlotHandle) and h.figure is h.axes.figure and h.lines
    assert h.get_title() == h.axes.get_title()  # reads as its axes
    plt.close(h.figure)

    fig, ax = plt.subplots()
    h = r.plot(ax=ax, color="#123456", lw=3.5)
    assert h.axes is ax and len(fig.axes) == (2 if h.twin is not None else 1)
    assert all(matplotlib.colors.to_hex(l.get_color()) == "#123456" and l.get_linewidth() == 3.5 for l in h.lines)
    others = [l for a in fig.axes for l in a.lines if l not in h.lines]
    assert all(matplotlib.colors.to_hex(l.get_color()) != "#123456" for l in others)
    plt.close(fig)


def test_sweep_map_forwards_to_the_mesh(desktop_spec):
    from stabkit.sweep import run_sweep

    r = run_sweep(desktop_spec, "virtual-wall", ["K=1:40:4", "B=0:0.004:3"], duration=0.2, n_workers=1, progress=False)
    h = r.plot(kind="bounded", alpha=0.25)
    assert h.lines[0].get_alpha() == 0.25 and h.lines[0] in h.axes.collections
    plt.close(h.figure)


def test_merged_takes_the_callers_alias_over_the_default():
    assert merged({"linewidth": 1, "color": "r"}, {"lw": 2}) == {"color": "r", "lw": 2}
    assert merged({"ls": "--"}, {"linestyle": ":"}) == {"linestyle": ":"}


def test_unknown_series_draws_nothing():
    before = plt.get_fignums()
    with pytest.raises(Exception, match="unknown series"):
        RESULTS["simulation"].plot(what=("theta", "nope"))
    assert plt.get_fignums() == before
