"""Nyquist regions (paper sec. 2, Fig. 3) against independent computations.

V is checked as the image of random passive impedances; R_H* as the image of
V through T/(e^{jwT} - 1); the intersection test against a brute-force
Colgate-Schenkel sweep written here; the first-contact stiffness against a
dense search and the literature values 2b/T and 2b/((2d+1)T).
"""
import numpy as np
import pytest

from stabkit.analysis.regions import min_contact_stiffness, nyquist_regions
from stabkit.analysis.transfer import wall_tf
from stabkit.errors import InputError

from devices import BENCH

J, b, T = BENCH.J, BENCH.b, BENCH.T
rng = np.random.default_rng(7)


def cs_max(num, den, T, n=20001):
    """max over (0, pi] of T Re{(1 - e^{-jt}) H(e^{jt})} / (2 (1 - cos t)), brute force."""
    t = np.linspace(np.pi / n, np.pi, n)
    z = np.exp(1j * t)
    Hz = np.polyval(num, z) / np.polyval(den, z)
    g = T * np.real((1 - 1 / z) * Hz) / (2 * (1 - np.cos(t)))
    return g.max()


def random_passive_Z(n):
    """Re >= 0, any reactance, plus a few purely reactive ones (boundary)."""
    re = rng.exponential(scale=rng.choice([1e-4, 1e-2, 1.0, 100.0], size=n))
    im = rng.normal(size=n) * rng.choice([1e-4, 1e-2, 1.0, 100.0], size=n)
    return re + 1j * im


def test_V_is_the_disk_image_of_the_passive_half_plane():
    w = 123.0
    Z0 = random_passive_Z(5000)
    v = 1.0 / (1j * w * J + b + Z0)  # admittance of device + any passive operator
    assert np.all(np.abs(v - 1 / (2 * b)) <= 1 / (2 * b) * (1 + 1e-12))
    vb = 1.0 / (1j * w * J + b + 1j * rng.normal(size=500) * 10.0 ** rng.uniform(-4, 3, 500))
    assert np.allclose(np.abs(vb - 1 / (2 * b)), 1 / (2 * b), rtol=1e-9)  # boundary: lossless Z0
    # onto: every point of the disk comes from a passive Z0 (containing the -jwJ needed)
    p = 1 / (2 * b) + (1 / (2 * b)) * np.sqrt(rng.uniform(0, 1, 2000)) * np.exp(2j * np.pi * rng.uniform(0, 1, 2000))
    Z0_back = 1 / p - b - 1j * w * J
    assert np.all(Z0_back.real >= -1e-9 * np.abs(Z0_back))
    # the module's passive region is V/(jw)
    r = nyquist_regions(J, b, T, omega=[w], mode="passive")
    assert np.isclose(r.centre[0] * 1j * w, 1 / (2 * b))
    assert np.isclose(r.radius[0] * w, 1 / (2 * b))


@pytest.mark.parametrize("theta", [1e-3, 0.1, 1.0, 2.5, np.pi])
def test_R_H_star_is_V_through_the_sampled_integrator(theta):
    w = theta / T
    r = nyquist_regions(J, b, T, omega=[w])
    C, R = r.centre[0], r.radius[0]
    Z0 = random_passive_Z(3000)
    img = (T / (np.exp(1j * theta) - 1)) / (1j * w * J + b + Z0)
    assert np.all(np.abs(img - C) <= R * (1 + 1e-9))
    bnd = (T / (np.exp(1j * theta) - 1)) / (b + 1j * np.linspace(-1e4, 1e4, 301))
    assert np.allclose(np.abs(bnd - C), R, rtol=1e-9)
    # every circle passes through 0 and -T/(2b); the centre is in the third quadrant
    assert np.isclose(abs(0 - C), R, rtol=1e-12)
    assert np.isclose(abs(-T / (2 * b) - C), R, rtol=1e-9)
    assert C.real < 0 and C.imag <= 1e-12 * R
    # small wT: close to V/(jw) shifted by -T/2 V (paper: "shifted to the third quadrant")
    if theta < 0.01:
        assert abs(C - (1 / (1j * w) - T / 2) / (2 * b)) < 1e-5 * R


def test_first_contact_stiffness_vs_dense_search_and_literature():
    for d in range(4):
        k = min_contact_stiffness(J, b, T, delay=d)
        assert np.isclose(k.K, 2 * b / ((2 * d + 1) * T), rtol=1e-12)  # Colgate & Schenkel with delay
        # independent: bisection on K of the brute-force CS sweep for H = K z^-d
        lo, hi = 0.0, 100.0
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            num, den = wall_tf(mid, 0.0, T, d)
            lo, hi = (lo, mid) if cs_max(num, den, T, 50001) >= b else (mid, hi)
        assert np.isclose(k.K, hi, rtol=2e-4), d
        # and the regions: just below no contact, just above contact
        assert not nyquist_regions(J, b, T, H=wall_tf(0.999 * k.K, 0, T, d)).intersects
        assert nyquist_regions(J, b, T, H=wall_tf(1.001 * k.K, 0, T, d)).intersects
    assert np.isclose(min_contact_stiffness(J, b, T).K, 25.0)  # bench: k_lim = 2b/T


def test_spring_first_contact_point():
    K = 30.0
    r = nyquist_regions(J, b, T, H=wall_tf(K, 0.0, T))
    assert r.intersects
    assert np.isclose(r.contact_gain, 2 * b / (K * T), rtol=1e-9)
    assert np.isclose(r.first_contact_point, -T / (2 * b), rtol=1e-9)
    assert r.first_contact_omega == r.omega[0]  # contact "as w -> 0" (ties: lowest w)
    r1 = nyquist_regions(J, b, T, H=wall_tf(K, 0.0, T, 1))
    assert r1.first_contact_omega == r1.omega[0]
    assert np.isclose(r1.contact_gain, 2 * b / (3 * K * T), rtol=1e-6)


def random_stable_H():
    """Random proper H(z) of order 1..3, poles inside the unit circle, random gain."""
    n = rng.integers(1, 4)
    poles = []
    while len(poles) < n:
        if n - len(poles) >= 2 and rng.uniform() < 0.5:
            p = rng.uniform(0, 0.95) * np.exp(1j * rng.uniform(0, np.pi))
            poles += [p, np.conj(p)]
        else:
            poles.append(rng.uniform(-0.95, 0.95))
    zeros = rng.uniform(-1.5, 1.5, size=rng.integers(0, n + 1))
    num = np.atleast_1d(np.real(np.poly(zeros))) * 10.0 ** rng.uniform(0, 2) * rng.choice([-1, 1])
    den = np.real(np.poly(poles))
    return num, den


def test_intersection_equals_colgate_schenkel_violation():
    n_true = n_false = 0
    cases = [wall_tf(K, B, T, d) for K in (5.0, 20.0, 24.0, 26.0, 60.0) for B in (-1e-3, 0.0, 4e-4, 2e-3) for d in (0, 1, 2)]
    while len(cases) < 160:
        cases.append(random_stable_H())
    for num, den in cases:
        g = cs_max(num, den, T)
        if abs(g - b) < 2e-3 * b:  # too close to the boundary to decide on a grid: shift it
            num = num * 0.9
            g = cs_max(num, den, T)
        theta = np.linspace(np.pi / 20001, np.pi, 20001)
        r = nyquist_regions(J, b, T, H=(num, den), omega=theta / T)
        assert r.intersects == (g >= b)
        assert np.isclose(r.contact_gain, b / g if g > 0 else np.inf, rtol=1e-9)
        n_true += r.intersects
        n_false += not r.intersects
        # passive (brake) interface: never an intersection, whatever H
        rp = nyquist_regions(J, b, T, H=(num, den), omega=theta[::50] / T, mode="passive")
        assert not rp.intersects and rp.contact_gain == np.inf
    assert n_true > 20 and n_false > 20


def test_brake_locus_in_left_half_plane():
    """Paper: brake + environment impedance in the right half plane, so -1/Z in the left."""
    r = nyquist_regions(J, b, T, H=wall_tf(200.0, -5e-3, T, 2), mode="passive")
    Zb = -1.0 / (r.locus * 1j * r.omega)  # impedance of the rendered brake, H_b/(jw)
    assert np.all(Zb.real > 0)
    # compare the active region test on the same environment: intersects
    assert nyquist_regions(J, b, T, H=wall_tf(200.0, -5e-3, T, 2)).intersects


def test_plot_and_result_api():
    r = nyquist_regions(J, b, T, H=wall_tf(30.0, 0.0, T))
    ax = r.plot()
    assert ax.get_xlabel().startswith("Re") and ax.get_ylabel().startswith("Im")
    assert len(ax.patches) > 3
    rp = nyquist_regions(J, b, T, H=wall_tf(30.0, 0.0, T), mode="passive")
    rp.plot()
    d = r.as_dict()
    assert d["intersects"] is True and d["mode"] == "active"
    assert "RegionsResult" in r._repr_html_()
    assert nyquist_regions(J, b, T).locus is None


def test_input_errors():
    with pytest.raises(InputError) as e:
        nyquist_regions(J, 0.0, T)
    assert e.value.field == "b"
    with pytest.raises(InputError) as e:
        nyquist_regions(J, b, T, mode="hybrid")
    assert e.value.field == "mode"
    with pytest.raises(InputError) as e:
        nyquist_regions(J, b, T, omega=[2 * np.pi / T])
    assert e.value.field == "omega"
    with pytest.raises(InputError):
        nyquist_regions(J, b, T, H=([1, 2, 3], [1, 0]))  # improper
    with pytest.raises(InputError) as e:
        min_contact_stiffness(J, b, T, delay=-1)
    assert e.value.field == "delay"


def test_numpy_disks_are_the_sympy_derivation():
    # nyquist_regions evaluates R_H* without sympy: the same expressions as the derivation
    from stabkit.analysis.regions import _active_disks, _region_closed_form

    cf = _region_closed_form()
    theta = np.concatenate([np.geomspace(1e-6, np.pi, 3000), rng.uniform(1e-3, np.pi, 500)])
    for T_, b_ in ((T, b), (1e-3, 0.07), (5e-5, 3.0)):
        centre, radius = _active_disks(theta, T_, b_)
        assert np.allclose(centre.real, cf["centre_re"](theta, T_, b_), rtol=1e-14, atol=0)
        assert np.allclose(centre.imag, cf["centre_im"](theta, T_, b_), rtol=1e-14, atol=0)
        assert np.allclose(radius, cf["radius"](theta, T_, b_), rtol=1e-14, atol=0)
        # and the geometry the module states: every circle passes through 0 and -T/(2b)
        # (above theta ~ 1e-2: below, cos(theta) - 1 cancels in both forms)
        ok = theta > 1e-2
        assert np.allclose(np.abs(centre[ok]), radius[ok], rtol=1e-9)
        assert np.allclose(np.abs(-T_ / (2 * b_) - centre[ok]), radius[ok], rtol=1e-9)
