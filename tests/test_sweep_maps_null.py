"""Agreement maps of a sweep that no analysis predicts anywhere draw the simulation's answer alone.

Energy bounding with the paper's observer has no passivity prediction (its observer credits the
brake at the speed before it engaged, tests/test_energy_bounding_observer.py) and an active spring
no stability one: every cell is null. The report's [report] sweep of such a scenario used to fail
with a matplotlib error (a figure of zero panels).
"""
import numpy as np

from stabkit.report.sweep_maps import caption, maps_page, maps_png
from stabkit.spec import load_default
from stabkit.sweep import run_sweep


def test_all_null_maps_render():
    res = run_sweep(load_default(), "energy-bounding", ["environment.k2=10:400:2", "operator.stiffness=5:40:2"],
                    duration=0.3, n_workers=1)
    assert all(x is None for x in np.asarray(res.points["predicted_passive"]).tolist())
    page = maps_page(res)
    assert page.count("no prediction") >= 2 and "<svg" in page
    assert "passive no prediction" in caption(res)
    assert maps_png(res)[:4] == b"\x89PNG"


def test_text_summary_names_the_unpredicted_properties():
    res = run_sweep(load_default(), "energy-bounding", ["environment.k2=10:400:2"], duration=0.3, n_workers=1)
    text = res.as_text()
    assert "measured passive" in text and "no prediction at any point" in text
