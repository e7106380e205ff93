"""``analysis.bounds.tf_bounds`` (``stabkit bounds --tf``) with the device's delays and a current loop.

Checked against ``colgate_schenkel`` called with the same arguments, and against a dense frequency
sweep of the passivity condition written out here: for ``theta[n] = Re(X e^{jwn})`` and any motion
between the samples, the port absorbs at least ``b dtheta^2/T - taubar dtheta - int (tau - taubar)^2
dt / (4b)`` per sample (the Lagrange infimum over the intersample motion, ``taubar`` the interval
mean of the shaft torque). The torque on the interval is rebuilt from phasors: the held command
``u[n-d-1]`` until ``t_f``, then ``u[n-d]``, through the first-order current loop, integrated by
Gauss-Legendre quadrature on each piece. ``b_min`` is the largest positive root over the sweep.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from stabkit.analysis.bounds import tf_bounds
from stabkit.analysis.passivity import colgate_schenkel
from stabkit.models import Device

NUM, DEN = [10.0, 0.0], [1.0, -0.5]  # H = 10 z/(z - 0.5): a spring with a lagging damper


def _pieces(w: np.ndarray, G: np.ndarray, T: float, tf: float, lag: float, nodes: int = 64):
    """Phasors of the shaft torque at the quadrature nodes of [0, t_f) and [t_f, T), and the weights."""
    z = np.exp(1j * w)
    new, old = -G, -G / z  # u[n-d] and u[n-d-1] per unit X
    x, wq = np.polynomial.legendre.leggauss(nodes)
    out = []
    lengths = [(tf, old), (T - tf, new)]
    if lag:
        e1, e2 = np.exp(-tf / lag), np.exp(-(T - tf) / lag)
        start = (new * (1 - e2) + e2 * (1 - e1) * old) / (z - e1 * e2)  # tau_m(nT): periodic steady state
    for length, cmd in lengths:
        if length <= 0:
            continue
        r = 0.5 * length * (x + 1.0)
        if lag:
            tau = cmd[:, None] + (start - cmd)[:, None] * np.exp(-r / lag)[None, :]
            start = cmd + (start - cmd) * np.exp(-length / lag)
        else:
            tau = np.repeat(cmd[:, None], r.size, axis=1)
        out.append((tau, 0.5 * length * wq))
    return out


def sweep_b_min(num, den, T: float, d: int, tf: float, lag: float) -> float:
    w = np.concatenate([np.geomspace(1e-5, 1e-2, 3000), np.linspace(1e-2, np.pi - 1e-9, 60001)])
    z = np.exp(1j * w)
    G = np.polyval(num, z) / np.polyval(den, z) * z ** (-d)
    dth = 2j * np.sin(w / 2) * np.exp(1j * w / 2)  # e^{jw} - 1 without cancellation
    pieces = _pieces(w, G, T, tf, lag)
    mean = sum((tau * wq).sum(axis=1) for tau, wq in pieces) / T
    S = sum((np.abs(tau - mean[:, None]) ** 2 * wq).sum(axis=1) for tau, wq in pieces)
    R = np.real(mean * np.conj(dth))
    P = np.abs(dth) ** 2 / T
    return float(np.max((R + np.sqrt(R**2 + P * S)) / (2 * P)))  # root of P b^2 - R b - S/4


@pytest.mark.parametrize("d, tf_frac, lag_frac", [(0, 0.5, 0.0), (1, 0.25, 0.0), (1, 0.25, 1.0), (0, 0.0, 0.5)])
def test_b_min_with_the_device_delays_and_a_current_loop(d, tf_frac, lag_frac):
    T = 5e-4
    dev = Device(J=1e-3, b=0.02, T=T, delay=d, fractional_delay=tf_frac * T)
    r = tf_bounds((NUM, DEN), dev, **({"current_lag": lag_frac * T} if lag_frac else {}))
    cs = colgate_schenkel((NUM, DEN), T, delay=d, b=dev.b, current_lag=lag_frac * T, fractional_delay=tf_frac * T)
    assert r.b_min == cs.b_min and r.passive == bool(cs.passive) and r.omega_worst == cs.omega_worst
    assert r.b_min == pytest.approx(sweep_b_min(NUM, DEN, T, d, tf_frac * T, lag_frac * T), rel=1e-5)
    assert r.passive == (dev.b >= r.b_min)
    # the delays and the lag raise b_min above the device without them (what tf_bounds printed before)
    bare = colgate_schenkel((NUM, DEN), T, delay=d, b=dev.b)
    assert r.b_min > bare.b_min * (1 + 1e-3)


def test_the_sweep_is_colgate_schenkel_without_delays():
    # the sweep's own check: no fractional delay, no lag is Colgate & Schenkel's closed form
    T = 5e-4
    assert sweep_b_min(NUM, DEN, T, 1, 0.0, 0.0) == pytest.approx(colgate_schenkel((NUM, DEN), T, delay=1).b_min, rel=1e-6)


def test_k_lim_keys_are_those_of_device_bounds():
    from stabkit.analysis.bounds import device_bounds

    T = 5e-4
    for dev in (Device(J=1e-3, b=0.02, T=T, delay=2), Device(J=1e-3, b=0.02, T=T, delay=1, fractional_delay=T / 4)):
        r, db = tf_bounds((NUM, DEN), dev), device_bounds(dev)
        assert r.k_lim == pytest.approx(2 * dev.b / T, rel=1e-12)  # 2b/T, the limit without delay
        assert (r.k_lim_delay, r.k_lim_formula) == (db.k_lim_delay, db.k_lim_formula)
        # the pure spring K = k_lim_delay is the passive limit: b_min(H = K) = b
        assert colgate_schenkel(([r.k_lim_delay], [1.0]), T, delay=dev.delay,
                                fractional_delay=dev.fractional_delay).b_min == pytest.approx(dev.b, rel=1e-6)
    assert tf_bounds((NUM, DEN), dataclasses.replace(dev, fractional_delay=0.0, delay=2)).k_lim_delay == \
        pytest.approx(2 * dev.b / (5 * T), rel=1e-12)
    assert "2b/(5T)" in tf_bounds((NUM, DEN), Device(J=1e-3, b=0.02, T=T, delay=2)).as_text()


def test_cli_tf_takes_the_specs_current_loop_and_brake_drag(tmp_path, capsys):
    """``stabkit bounds SPEC --tf``: the device's loop as simulated (drag in b, the motor's current loop)."""
    import json

    from stabkit.cli.main import main

    T, d, lag, b, drag = 5e-4, 1, 5e-4, 0.02, 0.005
    spec = tmp_path / "lagged.toml"
    spec.write_text(f"[device]\nJ = 1e-3\nb = {b}\nT = {T}\ndelay = {d}\n[motor]\ntau_max = 1.0\ncurrent_lag = {lag}\n"
                    f"[brake]\ntau_max = 1.0\nviscous = {drag}\n")
    assert main(["bounds", str(spec), "--tf", "10,0", "1,-0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["b_min"] == pytest.approx(sweep_b_min(NUM, DEN, T, d, 0.0, lag), rel=1e-5)
    assert out["b"] == pytest.approx(b + drag)
