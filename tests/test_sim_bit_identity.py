"""Simulator outputs against the reference recorded by ``tests/data/make_sim_reference.py``.

The script defines the runs (every controller and environment type, brake or
not, delays 0-2, current lag, velocity filter, both quantizers, operators,
friction, divergence, both engines, the general and the dedicated wall
kernel) and wrote ``tests/data/sim_reference.npz``: per run the SHA-256
digests of every SimResult field, a float fingerprint of every leaf with a
tolerance measured at generation time, and the environment it was made in.
A restructuring of the simulator must not change its results; a deliberate
change of a law must show. The test runs in one of two modes (each failure
message says which, and why):

* **bits**, when this environment is the recorded one (python, numpy, scipy,
  numba, llvmlite, BLAS, machine, the CPU features numpy dispatches on and the
  CPU LLVM targets for numba): every field must hash the same, not a single
  bit may move. On a failure the message also says whether the numbers are
  still within the numeric tolerances (then suspect the environment key).
* **numeric**, in any other environment, where the bits may legitimately
  differ (numpy's SIMD loops, LLVM's instruction choice, the BLAS under
  ``expm``): every float of the fingerprint (per member sum, sum of |x|,
  first, last and max |x| of each series; summaries as they are) must lie
  within its tolerance: ``1e-9`` of its scale (a summary that can sit at
  rounding level, such as ``ledger_error``, at least ``1e-9`` of the run's
  energy or angle scale), or, where rounding visibly moved it at generation
  time (quantized encoders, stick-slip, divergence: a rerun with J or b one
  ulp off, or the other engine, changed it), ten times the change that
  showed. Flags, reasons and event names must match exactly where no such
  rerun changed them.

``STABKIT_SIM_REFERENCE=numeric`` (or ``bits``) forces a mode.
"""
import importlib.util
import json
import pathlib

import numpy as np
import pytest

_HERE = pathlib.Path(__file__).parent / "data"
_spec = importlib.util.spec_from_file_location("make_sim_reference", _HERE / "make_sim_reference.py")
REF = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(REF)

_DATA = REF.load()
MODE, WHY = REF.mode(_DATA["env"])
RUNS = REF.keys()


def _numeric(res, key) -> list:
    return REF.compare_numeric(res, _DATA["leaves"][_DATA["row"][key]])


def test_reference_covers_every_run():
    assert sorted(_DATA["row"]) == sorted(key for _, _, key in RUNS)


def test_mode_follows_the_environment(monkeypatch):
    monkeypatch.delenv(REF.MODE_VAR, raising=False)
    here = REF.environment()
    assert REF.mode(here, here)[0] == "bits"
    other = dict(here, numpy_cpu=here["numpy_cpu"] + ",AVX512F_FAKE")
    got, why = REF.mode(other, here)
    assert got == "numeric" and "numpy_cpu" in why
    monkeypatch.setenv(REF.MODE_VAR, "numeric")
    assert REF.mode(here, here)[0] == "numeric"


def test_numeric_comparison_catches_a_small_change():
    """The fingerprint sees a 1e-6 relative change of one member's series and a flipped flag."""
    key = "energy_bounding-brake|numba"
    res = REF.run_case(next(c for c, e, k in RUNS if k == key), "numba")
    if MODE == "bits":  # the comparator must accept the unchanged result here in any mode
        assert _numeric(res, key) == []
    res.series["theta"][1, 100:] *= 1 + 1e-6
    assert any(m.startswith("series.theta") for m in _numeric(res, key))
    res.series["theta"][1, 100:] /= 1 + 1e-6
    res.stable[0] = not res.stable[0]
    assert any(m.startswith("stable") for m in _numeric(res, key))


@pytest.mark.parametrize("case,engine,key", RUNS, ids=[k for _, _, k in RUNS])
def test_bit_identical(case, engine, key):
    res = REF.run_case(case, engine)
    assert REF.fields(res) == _DATA["fields"]
    if MODE == "bits":
        got = REF.fingerprint(res)
        want = _DATA["digests"][_DATA["row"][key]]
        changed = [f for f, g, w in zip(_DATA["fields"], got, want) if not np.array_equal(g, w)]
        if changed:
            off = _numeric(res, key)
            verdict = ("and numerically too: " + "; ".join(off[:5])) if off else \
                "but numerically within the tolerances: does the environment key miss something the bits depend on?"
            pytest.fail(f"{key}: [mode bits: {WHY}] fields not bit-identical to the reference: {changed}, {verdict}")
    else:
        off = _numeric(res, key)
        assert not off, (f"{key}: [mode numeric: {WHY}] outside the tolerances of the reference "
                         f"({json.dumps(_DATA['meta'])}): " + "; ".join(off[:8]))
