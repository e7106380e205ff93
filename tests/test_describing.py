"""Describing functions and limit-cycle prediction.

Every describing function is checked against a numerical Fourier projection
of the nonlinearity (written here) applied to A sin t; the limit-cycle
solver against literature values, python-control on continuous systems and
FRDs, the continuous limit T -> 0, and an independent residual.
"""
import warnings

import control
import numpy as np
import pytest

from stabkit.analysis.describing import (
    brake_rendering_gain,
    coulomb_damping,
    describing_function,
    quantizer_bias,
)
from stabkit.analysis.limit_cycles import (
    LoopModel,
    predict_limit_cycles,
    wall_coulomb_loop,
    wall_loop,
    wall_quantization_loop,
    wall_saturation_loop,
)
from stabkit.errors import InputError

from devices import BENCH, ENCODER, MOTOR

NT = 2**16
TT = (np.arange(NT) + 0.5) * (2 * np.pi / NT)  # midpoints: never exactly on a threshold
J, b, T = BENCH.J, BENCH.b, BENCH.T
Q = 2 * np.pi / ENCODER.counts_per_rev
TAU = MOTOR.tau_max


def fourier_N(y, A):
    """(b1 + j a1)/A by the rectangle rule on one period (y: rows = amplitudes)."""
    b1 = 2 * np.mean(y * np.sin(TT), axis=-1)
    a1 = 2 * np.mean(y * np.cos(TT), axis=-1)
    return (b1 + 1j * a1) / A


AMPS = np.concatenate([np.geomspace(0.05, 40, 37), [0.5001, 0.7071, 1.4999, 2.5]])


@pytest.mark.parametrize("x0", [0.0, 0.13, 0.5, -0.37])
def test_quantizers_vs_fourier(x0):
    q = 1.0
    A = AMPS[:, None]
    x = x0 + A * np.sin(TT)
    for kind, f in [("quantizer", lambda v: q * np.round(v / q)), ("floor", lambda v: q * np.floor(v / q))]:
        y = f(x)
        N = describing_function(kind, AMPS, q=q, offset=x0)
        Nn = fourier_N(y, AMPS)
        assert np.allclose(N, Nn, atol=5e-4, rtol=1e-3), kind
        assert np.all(N.imag == 0)
        assert np.allclose(quantizer_bias(AMPS, q, kind, x0), y.mean(axis=1), atol=5e-4)


def test_quantizer_literature_values():
    q = 0.01
    # mid-tread: zero below q/2, maximum 4/pi at A = q/sqrt(2) (Gelb & Vander Velde)
    assert np.all(describing_function("quantizer", [0.1 * q, 0.49 * q], q=q) == 0)
    A = np.linspace(0.51 * q, 1.49 * q, 2001)
    N = describing_function("quantizer", A, q=q).real
    assert np.isclose(N.max(), 4 / np.pi, rtol=1e-6)
    assert np.isclose(A[np.argmax(N)], q / np.sqrt(2), rtol=1e-3)
    # N -> 1 for A >> q
    assert abs(describing_function("quantizer", 500 * q, q=q)[()] - 1) < 1e-3
    # floor quantizer centred on an edge: relay q/2 for A < q, mean -q/2
    assert np.allclose(describing_function("floor", [0.3 * q], q=q), 2 * q / (np.pi * 0.3 * q))
    assert np.allclose(quantizer_bias([0.3 * q, 3.7 * q], q, "floor"), -q / 2)
    # floor centred mid-count equals the rounding quantizer
    A = np.geomspace(0.2 * q, 20 * q, 50)
    assert np.allclose(describing_function("floor", A, q=q, offset=q / 2), describing_function("quantizer", A, q=q))


def test_saturation_relay_coulomb_vs_fourier():
    A = AMPS[:, None]
    x = A * np.sin(TT)
    # saturation, slope 2, breakpoint 0.7
    y = 2.0 * np.clip(x, -0.7, 0.7)
    assert np.allclose(describing_function("saturation", AMPS, limit=0.7, slope=2.0), fourier_N(y, AMPS), atol=1e-4)
    # ideal relay and dead zone relay
    y = 1.5 * np.sign(x)
    assert np.allclose(describing_function("relay", AMPS, M=1.5), fourier_N(y, AMPS), rtol=1e-3)
    y = 1.5 * np.sign(x) * (np.abs(x) > 0.4)
    assert np.allclose(describing_function("relay", AMPS, M=1.5, deadzone=0.4), fourier_N(y, AMPS), atol=5e-4)
    # relay with hysteresis: simulate the switching state over two periods
    h = 0.3
    Ah = AMPS[AMPS > h]
    for a in Ah:
        xs = a * np.sin(np.concatenate([TT, TT + 2 * np.pi]))
        state, ys = -1.0, np.empty_like(xs)
        up = xs >= h
        dn = xs <= -h
        for i in range(xs.size):  # small loop; vectorised below would hide the logic
            if up[i]:
                state = 1.0
            elif dn[i]:
                state = -1.0
            ys[i] = state
        Nn = fourier_N(ys[NT:], a)
        N = describing_function("relay", a, M=1.0, hysteresis=h)
        assert abs(N - Nn) < 2e-3 * abs(Nn) + 1e-4, a
        assert N.imag < 0  # lag
    # Coulomb friction, position input, tau = -N theta
    fc = 0.02
    y = -fc * np.sign(np.cos(TT)) * np.ones_like(A)  # tau for theta = A sin t (velocity ~ cos t)
    N = describing_function("coulomb", AMPS, f_c=fc)
    assert np.allclose(N, -fourier_N(y, AMPS), rtol=1e-3)
    w = 37.0
    assert np.allclose(coulomb_damping(AMPS, w, fc), N.imag / w)


def test_brake_rendering_gain_vs_fourier():
    rng = np.random.default_rng(1)
    H = rng.normal(size=40) * 30 + 1j * rng.normal(size=40) * 30
    for Hk in H:
        A = 0.01
        theta = A * np.sin(TT)
        ref = np.abs(Hk) * A * np.abs(np.sin(TT + np.angle(Hk)))  # |tau_h| with tau_h = -H theta
        tau_b = -ref * np.sign(np.cos(TT))
        Hb = -fourier_N(tau_b, A)  # tau = -H_b theta
        assert abs(brake_rendering_gain(Hk) - Hb) < 1e-3 * abs(Hk)
        # dissipative: mean power -tau*omega >= 0, i.e. Im H_b > 0
        assert brake_rendering_gain(Hk).imag >= 2 / np.pi * abs(Hk) * (1 - 1e-12)
    del theta


def test_input_errors():
    with pytest.raises(InputError) as e:
        describing_function("quantizer", [-1.0], q=0.1)
    assert e.value.field == "A"
    with pytest.raises(InputError) as e:
        describing_function("quantizer", 1.0, q=0.0)
    assert e.value.field == "q"
    with pytest.raises(InputError):
        describing_function("nope", 1.0)
    with pytest.raises(InputError):
        describing_function("saturation", 1.0, lim=1.0)
    with pytest.raises(InputError):
        predict_limit_cycles(control.tf([1], [1, 1]), "relay", params={"M": -1})
    with pytest.raises(InputError):
        predict_limit_cycles(42, "relay", params={"M": 1})
    with pytest.raises(InputError):
        wall_quantization_loop(J, b, T, 20.0, counts_per_rev=0)


# ----------------------------------------------------------------------------- limit cycles
G3 = control.tf([1.0], [1.0, 3.0, 2.0, 0.0])  # 1/(s(s+1)(s+2)): crossover at sqrt(2), |G| = 1/6


def test_continuous_literature_relay_and_saturation():
    r = predict_limit_cycles(G3, "relay", params={"M": 1.0})
    assert r.n_cycles == 1
    c = r.cycles[0]
    assert np.isclose(c.omega, np.sqrt(2), rtol=1e-9)
    assert np.isclose(c.amplitude, 4 / (6 * np.pi), rtol=1e-9)
    assert c.stable
    # python-control's own docstring example (continuous: its function is right there)
    H = control.tf([8], [1, 2, 2, 1])
    r = predict_limit_cycles(H, "saturation", params={"limit": 1.0})
    ref = control.describing_function_response(H, control.saturation_nonlinearity(1), np.linspace(1, 4, 200))
    (a_ref, w_ref), = ref.intersections
    assert r.n_cycles == 1 and r.cycles[0].stable
    assert np.isclose(r.cycles[0].amplitude, a_ref, rtol=1e-3)
    assert np.isclose(r.cycles[0].omega, w_ref, rtol=1e-4)


def test_discrete_tends_to_continuous_limit():
    """Sampled loop (ZOH) -> continuous prediction as T -> 0, error O(T)."""
    errs = []
    Ts_list = (1e-2, 1e-3, 1e-4, 1e-5)
    for Ts in Ts_list:
        Gd = control.sample_system(control.ss(G3), Ts, method="zoh")
        r = predict_limit_cycles(Gd, "relay", params={"M": 1.0})
        assert r.n_cycles == 1
        c = r.cycles[0]
        assert c.stable
        errs.append((abs(c.omega - np.sqrt(2)) / np.sqrt(2), abs(c.amplitude - 4 / (6 * np.pi)) / (4 / (6 * np.pi))))
        # the ZOH half-sample lag lowers the crossover: omega < sqrt(2)
        assert c.omega < np.sqrt(2)
    errs = np.array(errs)
    ratios = errs[:-1] / errs[1:]
    assert np.allclose(ratios, 10.0, rtol=0.05)  # first order in T
    assert errs[-1, 0] < 2e-5 and errs[-1, 1] < 2e-5
    assert errs[0, 0] > 1e-3  # the sampled loop is really different at coarse T
    # the transfer-function form of the same sampled loop gives the same answer at moderate T
    r_tf = predict_limit_cycles(control.sample_system(G3, 1e-2, method="zoh"), "relay", params={"M": 1.0})
    assert np.isclose(r_tf.cycles[0].omega, np.sqrt(2) * (1 - errs[0, 0]), rtol=1e-8)


def _bench_saturation_loop():
    return wall_saturation_loop(J, b, T, K=40.0, tau_max=TAU)


def test_discrete_wall_vs_frd_and_python_control_bug():
    loop = _bench_saturation_loop()
    r = predict_limit_cycles(loop)
    assert r.n_cycles == 1
    c = r.cycles[0]
    assert c.stable
    # (b) FRD of the exact unit-circle response, evaluated by python-control itself
    w = np.geomspace(1.0, np.pi / T * 0.999, 3000)
    resp = loop.system(np.exp(1j * w * T))
    frd = control.frd(resp, w, smooth=True)
    F = control.saturation_nonlinearity(TAU)
    amps = np.geomspace(0.31, 30, 300)
    ref = control.describing_function_response(frd, F, amps, w, refine=False)
    (a_ref, w_ref), = ref.intersections
    assert np.isclose(c.omega, w_ref, rtol=1e-4)
    assert np.isclose(c.amplitude, a_ref, rtol=1e-3)
    # our solver on the same FRD agrees too
    r2 = predict_limit_cycles(frd, "saturation", T=T, params={"limit": TAU})
    assert np.isclose(r2.cycles[0].omega, c.omega, rtol=1e-4)
    # (c) python-control 0.10.2 on the discrete system: wrong frequency (sin(wT) taken as w)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        bad = control.describing_function_response(loop.system, F, amps, w, refine=False)
    assert len(bad.intersections) >= 1
    w_bad = bad.intersections[0][1]
    assert abs(w_bad - c.omega) > 0.5 * c.omega
    assert np.isclose(w_bad, np.sin(c.omega * T), rtol=1e-3)


def test_harmonic_balance_residual_independent():
    """|1 + N L| with L from python-control's evaluation and N by numerical Fourier projection."""
    loops = [
        wall_quantization_loop(J, b, T, 20.0),
        wall_quantization_loop(J, b, T, 20.0, offset=0.0),
        wall_quantization_loop(J, b, T, 24.0, B=-2e-4, delay=0),
        _bench_saturation_loop(),
    ]
    seen = 0
    for loop in loops:
        r = predict_limit_cycles(loop)
        assert r.n_cycles >= 1
        for c in r.cycles:
            seen += 1
            assert c.residual < 1e-6
            L = complex(loop.system(np.exp(1j * c.omega * T)))
            x = loop.params.get("offset", 0.0) + c.amplitude * np.sin(TT)
            if loop.nonlinearity == "floor":
                y = loop.params["q"] * np.floor(x / loop.params["q"])
            elif loop.nonlinearity == "quantizer":
                y = loop.params["q"] * np.round(x / loop.params["q"])
            else:
                y = np.clip(x, -TAU, TAU)
            Nn = fourier_N(y, c.amplitude)
            assert abs(1 + Nn * L) < 2e-3
            assert np.isclose(c.frequency_hz, c.omega / (2 * np.pi))
    assert seen >= 5


def test_quantizer_cycles_pair_and_loeb():
    """Rounding quantizer, stable linear loop with gain margin g < 4/pi: two cycles
    on the rising and falling branch of N(A); Loeb: the small one unstable."""
    loop = wall_quantization_loop(J, b, T, 20.0, kind="quantizer")
    r = predict_limit_cycles(loop)
    assert r.n_cycles == 2
    small, large = r.cycles
    assert small.amplitude < Q / np.sqrt(2) < large.amplitude
    assert not small.stable and large.stable
    # gain margin of the linear loop from python-control (independent of our solver)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # python-control falls back to its 'frd' method
        gm, _, _, wpc, _, _ = control.stability_margins(loop.system)
    assert np.isclose(small.omega, wpc, rtol=1e-6)
    N = describing_function("quantizer", [small.amplitude, large.amplitude], q=Q).real
    assert np.allclose(N, gm, rtol=1e-9)
    # far below the limit (g > 4/pi) no cycle
    assert predict_limit_cycles(wall_quantization_loop(J, b, T, 15.0, kind="quantizer")).n_cycles == 0


def test_coulomb_cycle_and_complex_solver():
    # linear loop unstable (K > 2b/T): Coulomb friction gives an unstable cycle
    loop = wall_coulomb_loop(J, b, T, 40.0, coulomb=0.01)
    r = predict_limit_cycles(loop)
    assert r.n_cycles == 1
    c = r.cycles[0]
    assert not c.stable and c.residual < 1e-6
    # independent check of harmonic balance: -J w^2 + j b w + Zh H + j 4 fc/(pi A) = 0
    w = c.omega
    Zh = (1 - np.exp(-1j * w * T)) / (1j * w * T)
    Hw = 40.0
    lhs = -J * w**2 + 1j * b * w + Zh * Hw + 1j * 4 * 0.01 / (np.pi * c.amplitude)
    assert abs(lhs) < 1e-6 * (J * w**2)
    # passive wall: no cycle
    assert predict_limit_cycles(wall_coulomb_loop(J, b, T, 20.0, coulomb=0.01)).n_cycles == 0
    # hysteresis relay on G3 vs intersection found with python-control (continuous)
    r = predict_limit_cycles(G3, "relay", params={"M": 1.0, "hysteresis": 0.1})
    assert r.n_cycles == 1 and r.cycles[0].stable
    c = r.cycles[0]
    N = 4 / (np.pi * c.amplitude) * (np.sqrt(1 - (0.1 / c.amplitude) ** 2) - 1j * 0.1 / c.amplitude)
    L = complex(G3(1j * c.omega))
    assert abs(1 + N * L) < 1e-9


def test_loop_models_and_plot():
    loop = wall_loop(J, b, T, 20.0)
    assert isinstance(loop, LoopModel)
    w = np.array([10.0, 100.0, 1000.0])
    # L = H G_d: compare with python-control's own product
    Gd = control.sample_system(control.tf([1], [J, b, 0]), T, method="zoh")
    assert np.allclose(loop(w), (20.0 * Gd)(np.exp(1j * w * T)))
    frd = loop.frd(w)
    assert np.allclose(frd.eval(w).ravel(), loop(w))
    r = predict_limit_cycles(_bench_saturation_loop())
    ax = r.plot()
    assert ax.get_xlabel() == "Re"
    assert r.as_dict()["n_cycles"] == 1
    assert "LimitCycleResult" in r._repr_html_()


def test_frd_of_a_sampled_loop_is_sampled():
    """LoopModel.frd keeps the loop's T: python-control's own FRD of the same system has dt = T."""
    loop = wall_loop(J, b, T, 20.0, delay=1, current_lag=T / 2)
    w = np.geomspace(1.0, 0.999 * np.pi / T, 200)
    frd = loop.frd(w)
    ref = control.frd(loop.system, w)  # python-control evaluates the dt = T transfer function itself
    assert frd.dt == ref.dt == T and control.isdtime(frd, strict=True)
    assert np.allclose(frd.eval(w).ravel(), ref.eval(w).ravel(), rtol=1e-12, atol=0)
    cont = LoopModel(lambda om: 1.0 / (1j * om + 1.0), None)  # a continuous loop stays continuous
    assert cont.frd(w).dt == 0 and control.isctime(cont.frd(w), strict=True)
