"""Simulator outputs bit for bit against the fingerprints recorded before the core was restructured.

``tests/data/make_sim_reference.py`` defines the runs (every controller and
environment type, brake or not, delays 0-2, current lag, velocity filter,
both quantizers, operators, friction, divergence, both engines, the general
and the dedicated wall kernel) and wrote ``tests/data/sim_reference.npz``
from the code as it was then; every field of every SimResult must hash the
same now (a restructuring of the engines must not move a single bit).
"""
import importlib.util
import pathlib

import numpy as np
import pytest

_HERE = pathlib.Path(__file__).parent / "data"
_spec = importlib.util.spec_from_file_location("make_sim_reference", _HERE / "make_sim_reference.py")
REF = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(REF)

_DATA = np.load(REF.PATH)
_ROW = {str(k): i for i, k in enumerate(_DATA["runs"])}
_FIELDS = [str(f) for f in _DATA["fields"]]
RUNS = REF.keys()


def test_reference_covers_every_run():
    assert sorted(_ROW) == sorted(key for _, _, key in RUNS)


@pytest.mark.parametrize("case,engine,key", RUNS, ids=[k for _, _, k in RUNS])
def test_bit_identical(case, engine, key):
    res = REF.run_case(case, engine)
    assert REF.fields(res) == _FIELDS
    got = REF.fingerprint(res)
    want = _DATA["digests"][_ROW[key]]
    changed = [f for f, g, w in zip(_FIELDS, got, want) if not np.array_equal(g, w)]
    assert not changed, f"{key}: fields not bit-identical to the reference: {changed}"
