"""The power-sharing observer's floor on a delayed device: the delayed spring's creation.

A spring whose command reads the angle t_obs before the displacement the sec. 4.1 observer pairs it
with acts on the observer as a negative damper k t_obs (Diolaiti et al. 2006): over one push the
observer falls by about t_obs int k omega^2 dt more than the static integrals W_ret - W_in
(paper eq. 8-10), with t_obs = d T + t_f - T/2 (the command held over [kT, (k+1)T) paired with the
displacement over [(k-1)T, kT]; the current loop is not counted, the observer counting commands).
Checked against simulations of the roll of analyses/master2k_untuned.toml with an ideal encoder:

(a) for delays of 1, 3 and 2 samples + 0.1 ms (and with the motor's share saturated), the observer's
    excess over a closed-form W_ret - W_in is t_obs int k omega^2 dt, that integral taken here from
    the true angle and velocity (k1 compressing below tau_sat, k2 releasing below tau_max), within a
    second-order tolerance read from the run, and within the verdict's remainder bound;
(b) the current loop's lag leaves the observer's excess as it is;
(c) undelayed, the observer counts T/2 int k omega^2 dt less than the static integrals, and the
    verdict's floor is the undelayed one to 1e-12;
(d) on the untuned master itself the old floor fails and the new one holds; an observer below the
    new floor by a clear margin fails the row.
"""
import dataclasses
from pathlib import Path

import numpy as np
import pytest

from stabkit.models.controllers import PowerSharing
from stabkit.spec import load_spec
from stabkit.validation.paper_checks import _power_sharing_observer_verdict, delayed_spring_creation, one_sample_bound
from stabkit.validation.run import run_scenario

ROOT = Path(__file__).resolve().parents[1]
SPEC = load_spec(ROOT / "analyses" / "master2k_untuned.toml")
SCEN = SPEC.scenarios["power-sharing"]
T = SPEC.device.T
K1, K2, THETA_W = SCEN.environment.k1, SCEN.environment.k2, SCEN.environment.theta_w


def _push(delay, t_f, tau_sat=None, tau_max=None, lag=None, encoder=False):
    """The roll on the active spring with power sharing alone, on the master with its delay replaced."""
    motor = SPEC.motor
    if tau_max is not None:
        motor = dataclasses.replace(motor, tau_max=tau_max)
    if lag is not None:
        motor = dataclasses.replace(motor, current_lag=lag)
    spec = dataclasses.replace(SPEC, device=dataclasses.replace(SPEC.device, delay=delay, fractional_delay=t_f),
                               motor=motor, encoder=SPEC.encoder if encoder else None)
    scen = SCEN if tau_sat is None else dataclasses.replace(SCEN, controller=PowerSharing(tau_sat=tau_sat))
    return run_scenario(spec, scen)


def _limits(ps):
    return float(ps.params["tau_sat"]), float(ps.params["tau_max"])


def _static_creation(ps):
    """W_ret - W_in in closed form, to the deepest penetration of the true angle."""
    tau_sat, tau_max = _limits(ps)
    x = float(np.max(ps.series["theta"] - THETA_W))

    def work(k, limit):
        xs = min(x, limit / k)
        return 0.5 * k * xs * xs + limit * (x - xs)

    return work(K2, tau_max) - work(K1, tau_sat)


def _negative_damper(ps):
    """(int k omega^2 dt, int k |alpha omega| dt) with k1 compressing below tau_sat, k2 releasing below tau_max."""
    tau_sat, tau_max = _limits(ps)
    x, om = ps.series["theta"] - THETA_W, ps.series["omega"]
    compressing, releasing = (x > 0) & (om > 0) & (K1 * x < tau_sat), (x > 0) & (om < 0) & (K2 * x < tau_max)
    k = np.where(compressing, K1, np.where(releasing, K2, 0.0))
    alpha = np.gradient(om, T)
    return float(np.sum(k * om * om) * T), float(np.sum(k * np.abs(alpha * om)) * T)


def _excess(ps):
    """The observer's fall beyond the static creation, from its recorded series."""
    return -_static_creation(ps) - float(np.min(ps.series["E"]))


def _second_order(ps, delay, first_integral, rate_integral):
    """Relative tolerance: the pairing's span times int k |alpha omega| / int k omega^2.

    The neglected terms are the angle's curvature over the samples the pairing spans, (d + 1) T + t_f,
    against its slope: of that order relative to the first-order term (about 17 /s on this roll).
    """
    return ((delay + 1) * T + ps.fractional_delay) * rate_integral / first_integral


@pytest.mark.parametrize("delay, t_f, tau_sat, tau_max", [
    (1, 0.0, None, None), (3, 0.0, None, None), (2, 1.0e-4, None, None),
    (2, 1.0e-4, 0.01, 0.05),  # the motor's share saturated compressing (k1 x > tau_sat) and releasing
])
def test_the_observer_falls_by_the_delayed_springs_creation(delay, t_f, tau_sat, tau_max):
    ps = _push(delay, t_f, tau_sat, tau_max)
    if tau_sat is not None:
        x = float(np.max(ps.series["theta"] - THETA_W))
        assert K1 * x > tau_sat and K2 * x > tau_max  # both limits are reached: the slope-0 pieces are exercised
    integral, rate = _negative_damper(ps)
    t_obs = delay * T + ps.fractional_delay - T / 2
    estimate = t_obs * integral
    excess = _excess(ps)
    assert excess > 0.2 * T * integral  # the delay does lower the observer
    assert excess == pytest.approx(estimate, rel=_second_order(ps, delay, integral, rate))
    t_v, first, rest = delayed_spring_creation(ps, T, delay)
    assert t_v == pytest.approx(t_obs, rel=1e-12)
    assert first == pytest.approx(estimate, rel=0.02)  # its k from tau_h and omega_hat's sign, the test's from omega's
    assert abs(excess - first) <= rest < 0.35 * first  # the stated bound holds and leaves a floor that can fail


def test_the_current_loop_is_not_counted():
    """The observer counts commands: an 80 us current loop changes the rendered t_d by 80 us, not its excess."""
    no_lag, lag = _push(2, 1.0e-4, lag=0.0), _push(2, 1.0e-4, lag=8.0e-5)
    integral = _negative_damper(lag)[0]
    assert abs(_excess(lag) - _excess(no_lag)) < 0.02 * (2 * T + 1.0e-4 - T / 2) * integral
    assert abs(_excess(lag) - _excess(no_lag)) < 0.2 * 8.0e-5 * integral  # far below what the lag would add


def test_undelayed_the_observer_counts_less_and_the_floor_is_unchanged():
    ps = _push(0, 0.0)
    integral, rate = _negative_damper(ps)
    assert _excess(ps) == pytest.approx(-T / 2 * integral, rel=_second_order(ps, 0, integral, rate))
    assert delayed_spring_creation(ps, T, 0) == (-T / 2, 0.0, 0.0)
    assert delayed_spring_creation(_push(0, 0.4 * T), T, 0)[1:] == (0.0, 0.0)  # t_f < T/2: still t_obs < 0
    # the verdict's floor sits at -(W_ret - W_in) - one sample's cost to 1e-12, as without the delay term
    created = _static_creation(ps)
    tau_cmd = min(float(ps.params["tau_max"]), float(np.max(np.abs(ps.series["tau_h"]))))
    floor = -created - one_sample_bound(tau_cmd, ps.series["omega_hat"], T)
    for factor, status in ((1 - 1e-12, "agree"), (1 + 1e-12, "disagree")):
        judged = dataclasses.replace(ps, min_observer=floor * factor)
        assert _power_sharing_observer_verdict(judged, T, 1, None, 0).status == status


def test_the_untuned_master_needs_the_term_and_the_row_can_fail():
    ps = _push(SPEC.device.delay, SPEC.device.fractional_delay, lag=SPEC.motor.current_lag, encoder=True)
    d = SPEC.device.delay
    created = _static_creation(ps)
    tau_cmd = min(float(ps.params["tau_max"]), float(np.max(np.abs(ps.series["tau_h"]))))
    old_floor = -created - one_sample_bound(tau_cmd, ps.series["omega_hat"], T)
    _, first, rest = delayed_spring_creation(ps, T, d)
    new_floor = old_floor - first - rest
    e_min = float(ps.min_observer)
    assert new_floor < e_min < old_floor  # the finding of the spec's ledger entry, and its resolution
    assert _power_sharing_observer_verdict(ps, T, 1, None, d).status == "agree"
    assert _power_sharing_observer_verdict(ps, T, 1, None, 0).status == "disagree"  # the term is what it needed
    for e, status in ((new_floor * (1 - 1e-9), "agree"), (new_floor * (1 + 1e-9), "disagree"),
                      (new_floor - 0.05 * created, "disagree")):  # 0.28 mJ below: about the delay term itself
        assert _power_sharing_observer_verdict(dataclasses.replace(ps, min_observer=e), T, 1, None, d).status == status
