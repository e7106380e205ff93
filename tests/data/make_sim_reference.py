"""Reference of simulator outputs, for the bit-identity test.

``python tests/data/make_sim_reference.py`` is the one command that rebuilds
``sim_reference.npz`` beside this file. It runs :data:`CASES` (every
controller, every environment type, with and without brake, delay 0/1/2,
current lag, velocity filter, round/floor quantizer, batched members,
operators, Coulomb friction, divergence, both engines, the general numba
kernel and the dedicated wall kernel) and records, per run:

* ``digests``: for every field of every :class:`~stabkit.simulation.SimResult`,
  the first 16 bytes of the SHA-256 of its exact bytes (:func:`fingerprint`);
* a float fingerprint of every leaf of the result (:func:`leaves`): a series
  ``(..., n_t)`` gives per member its sum, sum of ``|x|``, first and last
  value and max ``|x|``; a summary (one value per member) and a scalar are
  kept as they are; integers, booleans and strings (flags, reasons, event
  names, shapes) are kept as digests;
* a tolerance for every float of that fingerprint,
  ``max(RTOL * scale, RTOL * 1e-3 * leaf scale, SAFETY * measured)`` (for
  the summaries of :data:`_PHYSICAL`, which can sit at rounding level, also
  at least ``RTOL`` of the run's energy or angle scale), where
  ``measured`` is the largest change of that float seen when the run is
  repeated with rounding-sized perturbations (:data:`PERTURBATIONS`: J and b
  one ulp off) and, for a case run by both engines, on the other engine. A
  run that is not sensitive to rounding keeps ``RTOL`` (1e-9) of its scale; a
  quantized, stick-slip, limit-cycling or diverging run, where one ulp can
  flip an encoder count, gets the spread it showed. An exact leaf that any
  perturbation changed is marked not robust;
* :func:`environment`: python, numpy, scipy, numba and llvmlite versions,
  the machine, the CPU features numpy dispatches on and the CPU name and
  features LLVM compiles the numba kernels for.

``tests/test_sim_bit_identity.py`` compares digests bit for bit when it runs
in the recorded environment, and the float fingerprints within their
tolerances (robust exact leaves still exactly) in any other (:func:`mode`).

Regenerate the file only for a change of behaviour made on purpose (or to
move the bits to another machine, from unchanged code). It takes about 5
minutes on 2 shared cores with numba's cache warm, plus the compilation
(about 8 minutes) on a fresh checkout: the sensitivity reruns cost three
times the reference runs.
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


PERTURBATIONS = (("J+1ulp", "J", np.inf), ("J-1ulp", "J", -np.inf), ("b+1ulp", "b", np.inf))
"""(name, Device field, direction) of the reruns that measure a run's sensitivity to rounding."""
RTOL = 1e-9
"""Relative tolerance of a float fingerprint of a run that rounding does not amplify."""
SAFETY = 10.0
"""Tolerance of a rounding-sensitive float: this many times the largest change the perturbations showed."""
MODE_VAR = "STABKIT_SIM_REFERENCE"
"""Environment variable that forces the comparison: ``bits`` or ``numeric`` (else chosen by :func:`mode`)."""
_STATS = ("sum", "sum|x|", "first", "last", "max|x|")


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


def _sha16(b: bytes) -> np.ndarray:
    return np.frombuffer(hashlib.sha256(b).digest()[:16], np.uint8)


def fields(res) -> list:
    """The SimResult's field names, in declaration order."""
    return [f.name for f in dataclasses.fields(res)]


def fingerprint(res) -> np.ndarray:
    """(n_fields, 16) uint8: the first 16 bytes of the SHA-256 of each field's exact content."""
    return np.array([_sha16(_digest(getattr(res, n))) for n in fields(res)])


# ---------------------------------------------------------------- environment

def environment() -> dict:
    """What the bits depend on besides the code: library versions and the CPU as numpy and numba use it.

    numpy picks its SIMD loops at import from the features in
    ``__cpu_features__`` (``NPY_DISABLE_CPU_FEATURES`` can switch some off);
    numba has LLVM compile for the host CPU name and features (or
    ``NUMBA_CPU_NAME`` / ``NUMBA_CPU_FEATURES``); scipy's ``expm`` calls
    the BLAS it was built with.
    """
    import platform

    import llvmlite
    import llvmlite.binding as llvm
    import numba
    import scipy
    from numpy._core._multiarray_umath import __cpu_features__

    # as numba's codegen reads them: NUMBA_CPU_NAME=generic alone means no features
    cpu = numba.config.CPU_NAME or llvm.get_host_cpu_name()
    feats = numba.config.CPU_FEATURES
    feats = llvm.get_host_cpu_features().flatten() if feats is None else feats
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["blas"]
        blas = f"{blas.get('name')} {blas.get('version')}"
    except Exception:  # the layout of show_config is not a stable API
        blas = "unknown"
    return {"python": platform.python_version(), "numpy": np.__version__, "scipy": scipy.__version__,
            "numba": numba.__version__, "llvmlite": llvmlite.__version__, "machine": platform.machine(),
            "numpy_cpu": ",".join(sorted(k for k, on in __cpu_features__.items() if on)),
            "numba_cpu": cpu + ":" + ",".join(sorted(f for f in feats.split(",") if f.startswith("+"))),
            "blas": blas}


def mode(recorded: dict, current: dict | None = None) -> tuple[str, str]:
    """``("bits" | "numeric", why)``: bits in the recorded environment, numbers elsewhere or when forced."""
    import os

    current = environment() if current is None else current
    forced = os.environ.get(MODE_VAR, "").strip().lower()
    if forced in ("bits", "numeric"):
        return forced, f"forced by {MODE_VAR}={forced}"
    diff = [f"{k}: recorded {recorded.get(k)!r}, here {current.get(k)!r}"
            for k in sorted(set(recorded) | set(current)) if recorded.get(k) != current.get(k)]
    if not diff:
        return "bits", "this environment is the one the reference was recorded in"
    return "numeric", "the environment differs from the recorded one (" + "; ".join(diff) + ")"


# ---------------------------------------------------------------- float fingerprint

def _walk(name, v, series_ndim):
    """(leaf name, "f" float array / "s" series array / "x" exact bytes) of one field, recursively."""
    if isinstance(v, dict):
        for k in sorted(v):
            yield from _walk(f"{name}.{k}", v[k], series_ndim)
    elif isinstance(v, list) and v and isinstance(v[0], list):  # events: per member [(t, name), ...]
        yield f"{name}.names", "x", repr([[n for _, n in m] for m in v]).encode()
        yield f"{name}.t", "s", np.array([t for m in v for t, _ in m], float)
    elif isinstance(v, (float, np.floating)) or (isinstance(v, np.ndarray) and v.dtype.kind == "f"):
        a = np.asarray(v, float)
        yield name, ("s" if a.ndim >= series_ndim or name == "t" else "f"), a
    else:
        yield name, "x", _digest(v)


def leaves(res) -> list:
    """``[(leaf name, kind, value)]`` of a SimResult: its float fingerprint and exact digests.

    kind ``"s"``: a series (an array with a time axis after the batch axes,
    or the event times) as per member ``sum, sum|x|, first, last, max|x|``;
    ``"f"``: any other float array or scalar, as it is; ``"x"``: the 16-byte
    digest of an integer, boolean or string leaf.
    """
    out = []
    for f in fields(res):
        for name, kind, v in _walk(f, getattr(res, f), len(res.batch_shape) + 1):
            if kind == "x":
                out.append((name, "x", _sha16(v)))
            elif kind == "f":
                out.append((name, "f", v.ravel()))
            else:
                rows = v.reshape(-1, v.shape[-1]) if v.size else np.zeros((1, 1))
                out.append((name, "s", _row_stats(rows).ravel()))
    return out


def _row_stats(rows: np.ndarray) -> np.ndarray:
    """(n_rows, 5): sum, sum |x|, first, last, max |x| of each row."""
    ab = np.abs(rows)
    return np.stack([rows.sum(-1), ab.sum(-1), rows[:, 0], rows[:, -1], ab.max(-1)], -1)


def _scales(val: np.ndarray, is_series: bool) -> np.ndarray:
    """Scale of each float of a leaf: sum |x| for the sums, max |x| for the points, |x| for a plain value."""
    fin = lambda a: np.where(np.isfinite(a), np.abs(a), 0.0)  # noqa: E731
    if not is_series:
        return fin(val)
    st = val.reshape(-1, 5)
    return np.repeat(fin(st[:, [1, 4]]), [2, 3], axis=1).ravel()


def _deviation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b|, 0 where both are the same non-finite value, inf where only one is finite."""
    same = (a == b) | (np.isnan(a) & np.isnan(b))
    both = np.isfinite(a) & np.isfinite(b)
    with np.errstate(invalid="ignore"):
        return np.where(same, 0.0, np.where(both, np.abs(a - b), np.inf))


# ---------------------------------------------------------------- reference file

def perturbed(case, field: str, direction: float):
    """The case with one Device field moved one ulp (a rounding-sized change of an input)."""
    name, engines, fast, args, kw = case
    dev = args[0]
    dev = dataclasses.replace(dev, **{field: float(np.nextafter(getattr(dev, field), direction))})
    return (name, engines, fast, (dev,) + tuple(args[1:]), kw)


_PHYSICAL = {"ledger_error": "energy", "min_operator_work": "energy", "min_motor_energy": "energy",
             "min_observer": "energy", "wall_measures.energy_rise": "energy", "wall_measures.H0": "energy",
             "tail_ptp": "angle", "max_penetration": "angle"}
"""Summaries that can sit at rounding level (a residual, a settled member's ripple): floor of their tolerance."""


def _physical_scales(ref: list) -> dict:
    """The run's energy scale (largest final ledger entry) and angle scale (largest theta, theta_w, theta0)."""
    def top(names):
        vals = [np.abs(v[np.isfinite(v)]) for n, k, v in ref if k != "x" and n in names]
        return max((float(a.max()) for a in vals if a.size), default=0.0)
    energy = top({n for n, _, _ in ref if n.startswith("final_ledger.")})
    return {"energy": energy, "angle": top({"series.theta", "params.theta_w", "params.theta0", "max_penetration"})}


def _tolerances(ref: list, others: list) -> tuple[list, list, int]:
    """Per float leaf its tolerances, per exact leaf whether it is robust, from the reruns ``others``.

    Also returns how many floats got their tolerance from the measured spread.

    A summary of :data:`_PHYSICAL` gets at least RTOL of the run's energy or
    angle scale: ``ledger_error`` is rounding only, its own value moves by
    100 % between machines.
    """
    tols, robust, measured = [], [], 0
    phys = _physical_scales(ref)
    by_name = [{n: v for n, _, v in o} for o in others]
    for name, kind, v in ref:
        alts = [o[name] for o in by_name if name in o]
        if kind == "x":
            robust.append(all(np.array_equal(v, a) for a in alts))
            continue
        dev = np.zeros_like(v)
        for a in alts:
            dev = np.maximum(dev, _deviation(v, a) if a.shape == v.shape else np.inf)
        scale = _scales(v, kind == "s")
        floor = max(RTOL * 1e-3 * scale.max(initial=0.0), RTOL * phys.get(_PHYSICAL.get(name), 0.0))
        tol = np.maximum(RTOL * scale, floor)
        measured += int(np.sum(SAFETY * dev > tol))
        tols.append(np.maximum(tol, SAFETY * dev))
    return tols, robust, measured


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


def _pack(names: list, refs: dict, tols: dict, robust: dict) -> dict:
    """The float fingerprints, tolerances and exact digests of every run as flat arrays for the npz."""
    run, leaf, kind, start, vals, tol, xdig, xrob = [], [], [], [], [], [], [], []
    nv = 0
    for i, key in enumerate(names):
        t_it, r_it = iter(tols[key]), iter(robust[key])
        for name, k, v in refs[key]:
            run.append(i), leaf.append(name), kind.append(k)
            if k == "x":
                start.append(len(xdig)), xdig.append(v), xrob.append(next(r_it))
            else:
                start.append(nv), vals.append(v), tol.append(next(t_it))
                nv += v.size
    return dict(leaf_run=np.array(run, np.int32), leaf_name=np.array(leaf), leaf_kind=np.array(kind),
                leaf_start=np.array(start, np.int64), values=np.concatenate(vals), tol=np.concatenate(tol),
                xdigests=np.array(xdig, np.uint8), xrobust=np.array(xrob, bool))


def load(path=PATH) -> dict:
    """The reference: ``env``, ``row`` (key -> index), ``fields``, ``digests`` and per run its ``leaves``.

    ``leaves[row]`` is a list of ``(name, kind, value, tolerance)`` with, for
    an exact leaf, ``tolerance`` True when it is robust to rounding.
    """
    import json

    d = np.load(path)
    runs = [str(k) for k in d["runs"]]
    per = [[] for _ in runs]
    vals, tol, xdig, xrob = d["values"], d["tol"], d["xdigests"], d["xrobust"]
    kinds, starts = d["leaf_kind"], d["leaf_start"]
    floats = kinds != "x"  # the float leaves lie one after the other in values: each stops where the next starts
    stop = dict(zip(np.flatnonzero(floats), np.append(starts[floats][1:], vals.size)))
    for i, (r, name, k, s) in enumerate(zip(d["leaf_run"], d["leaf_name"], kinds, starts)):
        if k == "x":
            per[r].append((str(name), "x", xdig[s], bool(xrob[s])))
        else:
            per[r].append((str(name), str(k), vals[s:stop[i]], tol[s:stop[i]]))
    return dict(env=json.loads(str(d["env"])), row={k: i for i, k in enumerate(runs)},
                fields=[str(f) for f in d["fields"]], digests=d["digests"], leaves=per,
                meta=json.loads(str(d["meta"])))


def compare_numeric(res, ref_leaves: list) -> list[str]:
    """What differs between a result and a run's float fingerprint beyond its tolerances ([] if nothing).

    Float leaves must lie within their tolerances; exact leaves must match
    where they are robust (a flag or event name that one ulp of an input
    could flip is not compared).
    """
    got = {n: (k, v) for n, k, v in leaves(res)}
    bad = [f"{n}: not in the reference" for n in sorted(set(got) - {r[0] for r in ref_leaves})]
    for name, kind, want, tol in ref_leaves:
        if name not in got or got[name][0] != kind:
            bad.append(f"{name}: missing or of another kind")
            continue
        g = got[name][1]
        if kind == "x":
            if tol and not np.array_equal(g, want):
                bad.append(f"{name}: exact content changed")
        elif g.shape != want.shape:
            bad.append(f"{name}: {g.size} numbers, reference {want.size}")
        else:
            over = _deviation(g, want) - tol
            if np.any(over > 0):
                j = int(np.argmax(over))
                what = _STATS[j % 5] + f" of row {j // 5}" if kind == "s" else f"value {j}"
                bad.append(f"{name} ({what}): {g[j]!r} vs {want[j]!r}, tolerance {tol[j]:.3g}")
    return bad


def main():
    import json
    import time

    t0 = time.time()
    names, digests, refs = [], [], {}
    for case, engine, key in keys():
        res = run_case(case, engine)
        names.append(key), digests.append(fingerprint(res))
        refs[key] = leaves(res)
    t1 = time.time()
    tols, robust, measured = {}, {}, {}
    for case, engine, key in keys():
        others = [leaves(run_case(perturbed(case, f, d), engine)) for _, f, d in PERTURBATIONS]
        others += [refs[f"{case[0]}|{e}"] for e in case[1] if e != engine]
        tols[key], robust[key], measured[key] = _tolerances(refs[key], others)
    packed = _pack(names, refs, tols, robust)
    meta = dict(rtol=RTOL, safety=SAFETY, perturbations=[p[0] for p in PERTURBATIONS] + ["other engine"])
    np.savez_compressed(PATH, runs=np.array(names), fields=np.array(fields(res)), digests=np.array(digests),
                        env=np.array(json.dumps(environment())), meta=np.array(json.dumps(meta)), **packed)
    sens = sum(bool(measured[k]) or not all(robust[k]) for k in names)
    print(f"{len(names)} runs x {len(fields(res))} fields -> {PATH}")
    print(f"reference runs {t1 - t0:.0f} s, sensitivity runs {time.time() - t1:.0f} s; {sens} runs have floats "
          f"({sum(measured.values())} in all) or exact leaves ({sum(not r for k in names for r in robust[k])}) "
          "that rounding-sized perturbations moved beyond RTOL")


if __name__ == "__main__":
    main()
