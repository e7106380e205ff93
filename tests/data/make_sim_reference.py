"""Reference fingerprints of simulator outputs, for the bit-identity test.

``python tests/data/make_sim_reference.py`` runs :data:`CASES` (every
controller, every environment type, with and without brake, delay 0/1/2,
current lag, velocity filter, round/floor quantizer, batched members,
operators, Coulomb friction, divergence, both engines, the general numba
kernel and the dedicated wall kernel) and writes, for every field of every
:class:`~stabkit.simulation.SimResult`, the first 16 bytes of the SHA-256 of
its exact bytes to ``sim_reference.npz`` beside this file. ``tests/test_sim_bit_identity.py``
reruns the cases and compares the digests: any change of a single bit of a
series, summary, ledger, event or flag fails it.

The file was generated from the simulator as it was before its core was split
into setup, engines and shared kernel steps; regenerate it only for a change
of behaviour made on purpose.
"""
from __future__ import annotations

import dataclasses
import hashlib
import pathlib
import sys

import numpy as np

from stabkit.models.actuators import Brake, Device, Encoder, Motor
from stabkit.models.controllers import (BrakeDamping, BrakeOnly, EnergyBounding, EnergyStiffnessBounding,
                                        KimRyuEnergyBounding, MotorOnly, PassivityController, PowerSharing,
                                        StiffnessBounding)
from stabkit.models.environment import (ActiveSpring, FunctionEnvironment, LTIEnvironment, SpringDamperWall,
                                        UnilateralWall)
from stabkit.models.operator import ImpedanceOperator, NoOperator, PushRelease, TorqueOperator

PATH = pathlib.Path(__file__).with_name("sim_reference.npz")

J, b, T = 1e-4, 2.5e-3, 2e-4
ENC = Encoder(2000)
MOTOR = Motor(0.302)
BRAKE = Brake(2.0, residual=0.005, viscous=1e-4)
CONTROLLERS = (MotorOnly(), BrakeOnly(), BrakeDamping(B_brake=0.02), PowerSharing(), EnergyBounding(),
               StiffnessBounding(), EnergyStiffnessBounding(), PassivityController(), KimRyuEnergyBounding())
PUSH = PushRelease(theta_end=0.05, t_start=0.002, t_in=0.02, t_hold=0.01, t_out=0.02)


def _fn_env(thq, om, state, t):
    """A soft unilateral spring with a counter as state (numpy engine only)."""
    return np.where(thq > 0.001, -15.0 * (thq - 0.001), 0.0), state + 1


def _cases():
    """(name, engines, wall fast path on?, args, kwargs) of every reference run."""
    dev = Device(J=J, b=b, T=T)
    wall = UnilateralWall(K=30.0, B=0.005, theta_w=0.001)
    rel = NoOperator(theta0=0.01)
    both = ("numpy", "numba")
    out = []
    for c in CONTROLLERS:
        for brake in (BRAKE, None):
            tag = "brake" if brake is not None else "nobrake"
            out.append((f"{c.name}-{tag}", both, True,
                        (dev, MOTOR, brake, ENC, rel, wall, c, 0.04),
                        dict(batch={"K": np.array([10.0, 60.0, 400.0])})))
        # pushed by a hand into a wall: the observers and brakes see both signs of power
        out.append((f"{c.name}-hand", both, True,
                    (Device(J=J, b=b, T=T, delay=1), MOTOR, BRAKE, ENC,
                     ImpedanceOperator(PUSH, m_h=2e-5, b_h=0.01, k_h=4.0), UnilateralWall(K=80.0, theta_w=0.02),
                     c, 0.06), dict(velocity_filter_hz=400.0)))
    envs = (("none", None), ("sdw", SpringDamperWall(K=40.0, B=0.01, theta_w=0.002)),
            ("lti3", LTIEnvironment(([30.0, -10.0, 2.0], [1.0, -0.5, 0.1]), theta_w=0.001)),
            ("uni-neg", UnilateralWall(K=30.0, side=-1, theta_w=0.02)),
            ("active", ActiveSpring(k1=20.0, theta_w=0.002)),
            ("active-neg", ActiveSpring(k1=20.0, theta_w=0.02, side=-1)))
    for name, env in envs:
        out.append((f"env-{name}", both, True, (dev, MOTOR, BRAKE, ENC, rel, env, EnergyBounding(), 0.04),
                    dict(batch={"theta0": np.array([0.0, 0.01, 0.03])})))
        out.append((f"env-{name}-motor", both, True, (dev, MOTOR, None, ENC, rel, env, MotorOnly(), 0.04),
                    dict(batch={"omega0": np.array([0.0, 1.0, -3.0])})))
    out.append(("env-function", ("numpy",), True,
                (dev, MOTOR, BRAKE, ENC, rel, FunctionEnvironment(_fn_env, state0=0), PowerSharing(), 0.03), {}))
    for d in (0, 1, 2):
        for quant in ("round", "floor"):
            out.append((f"delay{d}-{quant}", both, True,
                        (Device(J=J, b=b, T=T, delay=d), MOTOR, BRAKE, ENC, rel, wall, StiffnessBounding(), 0.04),
                        dict(quantizer=quant, batch={"K": np.array([5.0, 50.0])})))
    out.append(("lag-filter", both, True,
                (Device(J=J, b=b, T=T, delay=1), Motor(0.302, current_lag=3e-4), BRAKE, ENC, rel, wall,
                 EnergyStiffnessBounding(), 0.04), dict(velocity_filter_hz=300.0, record_every=3)))
    out.append(("lag-nobrake", both, True,
                (dev, Motor(0.302, current_lag=1e-4), None, None, rel, SpringDamperWall(K=30.0), MotorOnly(), 0.04),
                {}))
    out.append(("coulomb-substeps", both, True,
                (Device(J=J, b=b, T=T, coulomb=0.004), MOTOR, BRAKE, ENC, rel, wall, PowerSharing(), 0.04),
                dict(substeps=4, batch={"coulomb": np.array([0.0, 0.004, 0.05])})))
    out.append(("torque-linear", both, True,
                (dev, MOTOR, BRAKE, ENC,
                 TorqueOperator((np.array([0.0, 0.01, 0.03]), np.array([0.0, 0.05, -0.02]))),
                 wall, EnergyBounding(), 0.04), {}))
    out.append(("torque-zoh", both, True,
                (dev, MOTOR, None, ENC,
                 TorqueOperator((np.array([0.0, 0.01, 0.03]), np.array([0.0, 0.05, -0.02])), hold="zoh"),
                 wall, MotorOnly(), 0.04), {}))
    out.append(("diverging", both, True,
                (Device(J=J, b=b, T=T, delay=1), Motor(1e9), None, ENC, rel, SpringDamperWall(K=1.0), MotorOnly(),
                 0.1), dict(batch={"K": np.array([5.0, 2000.0, 20000.0])}, record_every=5)))
    out.append(("summaries-only", both, True,
                (dev, MOTOR, BRAKE, ENC, rel, wall, EnergyStiffnessBounding(), 0.05),
                dict(keep_series=False, events=False, batch={"K": np.linspace(1.0, 100.0, 7)})))
    out.append(("max-events", both, True,
                (dev, MOTOR, BRAKE, ENC, rel, wall, BrakeDamping(B_brake=0.01), 0.04), dict(max_events=3)))
    # the dedicated wall kernel, and the same runs on the general kernel
    K, B = np.meshgrid([0.0, 5.0, 30.0, 200.0, 2000.0], [-0.01, 0.0, 0.004, 0.05], indexing="ij")
    walls = (("sdw", SpringDamperWall(K=1.0), dict(batch={"K": K, "B": B})),
             ("sdw-summ", SpringDamperWall(K=1.0), dict(batch={"K": K, "B": B}, keep_series=False, events=False)),
             ("sdw-measures", SpringDamperWall(K=1.0),
              dict(batch={"K": K, "B": B}, keep_series=False, events=False, wall_measures=True, record_every=4)),
             ("uni", UnilateralWall(K=20.0, B=0.01, theta_w=0.002), dict(batch={"K": np.array([2.0, 20.0, 400.0])})),
             ("lti2", LTIEnvironment(([30.0, -10.0], [1.0, -0.5]), theta_w=0.001), dict(record_every=2)),
             ("lti1", LTIEnvironment(([40.0], [2.0])), dict(velocity_filter_hz=300.0)))
    for d, quant in ((0, "round"), (1, "floor"), (2, "round")):
        for name, env, kw in walls:
            kw = dict(kw, quantizer=quant)
            args = (Device(J=J, b=b, T=T, delay=d), MOTOR, None, ENC, rel, env, MotorOnly(), 0.06)
            out.append((f"wall-{name}-d{d}", ("numba",), True, args, kw))
            if not kw.get("wall_measures"):
                out.append((f"general-{name}-d{d}", ("numba",), False, args, kw))
    return out


def _digest(v) -> bytes:
    """Exact bytes of a result field (arrays with dtype and shape; dicts by key; lists by repr)."""
    if v is None:
        return b"None"
    if isinstance(v, dict):
        return b"{" + b",".join(k.encode() + b":" + _digest(v[k]) for k in sorted(v)) + b"}"
    if isinstance(v, np.ndarray):
        if v.dtype == object or v.dtype.kind in "US":
            return repr((v.shape, v.tolist())).encode()
        return f"{v.dtype.str}{v.shape}".encode() + np.ascontiguousarray(v).tobytes()
    if isinstance(v, (float, np.floating)):
        return float(v).hex().encode()
    if isinstance(v, list):
        return repr([[(float(t).hex(), n) for t, n in m] for m in v]).encode() if v and isinstance(v[0], list) \
            else repr(v).encode()
    return repr(v).encode()


def fields(res) -> list:
    """The SimResult's field names, in declaration order."""
    return [f.name for f in dataclasses.fields(res)]


def fingerprint(res) -> np.ndarray:
    """(n_fields, 16) uint8: the first 16 bytes of the SHA-256 of each field's exact content."""
    return np.array([np.frombuffer(hashlib.sha256(_digest(getattr(res, n))).digest()[:16], np.uint8)
                     for n in fields(res)])


def run_case(case, engine):
    """Run one case on one engine (the wall fast path switched as the case says)."""
    from stabkit.simulation import simulate

    sim = sys.modules["stabkit.simulation.simulate"]
    _, _, fast, args, kw = case
    old = sim._WALL_FASTPATH
    sim._WALL_FASTPATH = fast
    try:
        return simulate(*args, engine=engine, **kw)
    finally:
        sim._WALL_FASTPATH = old


CASES = _cases()


def keys():
    """(case, engine, key prefix) of every reference run."""
    return [(c, e, f"{c[0]}|{e}") for c in CASES for e in c[1]]


def main():
    names, digests = [], []
    for case, engine, key in keys():
        res = run_case(case, engine)
        names.append(key)
        digests.append(fingerprint(res))
    np.savez_compressed(PATH, runs=np.array(names), fields=np.array(fields(res)), digests=np.array(digests))
    print(f"{len(names)} runs x {len(fields(res))} fields -> {PATH}")


if __name__ == "__main__":
    main()
