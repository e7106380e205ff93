"""Every device spec in ``analyses/`` validates: no verdict disagrees, every skip says why.

The disagreements that are understood but not fixed yet are listed, with their
cause, in :data:`KNOWN_DISAGREEMENTS`; any other disagreement fails, and so
does a listed one that no longer disagrees.

One spec is one device (the paper's bench, a desktop axis, a voice-coil axis,
a robot joint, a knob, a brake-only handle...; each file's header says what
it models and where its numbers come from). For each, the checks of
``stabkit validate`` (:func:`stabkit.validation.run.validate`, in-process)
compare the analyses with simulations of that device; the test is
parametrized per spec so a failure names the device.

The not-applicable rule: a check the device does not support is not a
failure, but its reason must let the reader see *what* makes it inapplicable:
it names a number (a digit: ``coulomb = 0.02 N m``) or a spec field. A field
is a field name of ``docs/spec.md`` (generated from the loader;
``tests/test_spec_reference.py`` keeps it current) quoted (```coulomb```), in
an assignment or comparison (``coulomb = 0``, ``K > 25``) or, for names that
cannot be prose (``tau_max``, ``velocity_filter_hz``), anywhere; or a spec
table in brackets (``[brake]``, ``[scenarios.NAME]``). Prose alone ("the
motor did not saturate", "the device has Coulomb friction") does not pass.

Runtime: a validation simulates the device for every verdict group, about 1
to 4 minutes per spec on a loaded 2-core machine; the two tests of a spec
share one validation (``_validated``).
"""
from __future__ import annotations

import functools
import re
from pathlib import Path

import pytest

from stabkit.errors import StabkitError
from stabkit.spec import load_spec
from stabkit.validation.run import validate

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "analyses").glob("*.toml"))

pytestmark = pytest.mark.slow


def _spec_fields() -> frozenset[str]:
    """Every field name the spec reference lists (first column of its tables)."""
    text = (ROOT / "docs" / "spec.md").read_text()
    return frozenset(re.findall(r"^\| `([A-Za-z_][A-Za-z0-9_]*)` \|", text, flags=re.M))


FIELDS = _spec_fields()
_TABLE = re.compile(r"\[(device|motor|brake|encoder|operators|environments|controllers|scenarios|report)\b[^\]]*\]")


def names_number_or_field(reason: str) -> bool:
    """Whether ``reason`` names a number, a spec field or a spec table (see the module docstring).

    Parameters
    ----------
    reason : str
        A not-applicable verdict's reason.

    Returns
    -------
    bool
    """
    if re.search(r"\d", reason) or _TABLE.search(reason):
        return True
    for f in FIELDS:
        # Many field names are English words ("delay", "scenario", "mass"): those count only
        # quoted (`delay`) or as an assignment (delay = ...); identifiers like tau_max anywhere.
        quoted = re.search(rf"`{f}`|\b{f}\s*[=<>]", reason)
        if quoted or (re.search(r"[_0-9]", f) and re.search(rf"\b{f}\b", reason)):
            return True
    return False


@functools.lru_cache(maxsize=None)
def _validated(path: Path):
    """One validation per spec for both tests (None and the error text if validate refused or crashed)."""
    try:
        return validate(load_spec(path)), None
    except StabkitError as exc:  # a refusal or a crash inside an analysis: the device is not validated
        return None, f"{type(exc).__name__}: {exc}"


def _run_or_fail(path: Path):
    run, error = _validated(path)
    if run is None:
        pytest.fail(f"{path.name}: validate did not finish: {error}")
    return run


def test_the_field_list_is_read():
    """The field list comes from docs/spec.md: a broken parse would let every prose reason pass."""
    assert {"coulomb", "tau_max", "current_lag", "viscous", "velocity_filter_hz", "B_brake", "k_lim"} <= FIELDS
    assert names_number_or_field("[device] coulomb = 0.02 N m: the Coulomb threshold is checked instead")
    assert names_number_or_field("no [brake]")
    assert not names_number_or_field("the motor did not saturate while compressing")
    assert not names_number_or_field("no scenario runs energy bounding on an active spring")
    assert not names_number_or_field("the device has Coulomb friction, which the frictionless prediction leaves out")
    assert names_number_or_field("no scenario whose controller is `energy-bounding`: set `controller`")
    assert names_number_or_field("the motor never reached tau_max while compressing")


def test_there_are_devices_unlike_the_bench():
    assert len(SPECS) >= 8, [p.name for p in SPECS]


#: Disagreements understood and not fixed yet, per spec: (regex on the verdict name, why). The test
#: fails on any other disagreement AND on an entry that no longer disagrees (then remove it): the list
#: can only shrink honestly.
KNOWN_DISAGREEMENTS: dict[str, list[tuple[str, str]]] = {
    "linear3k_untuned": [
        (r"^energy-bounding observer never below 3 samples' cost",
         "a real finding on an untuned device: the observer goes to -0.025 J against the floor of 3 samples' "
         "cost (-0.006 J). The 20 um scale at 3 kHz gives omega_hat = 0 in 66 % of the samples; there P = 0, "
         "so eq. 11 leaves the motor on between the counts of the restoring motion and the observer pays the "
         "held torque times a count at each count. With a 2 um scale (-0.003 J) or a 100 Hz velocity filter "
         "(-0.0033 J) the floor holds"),
    ],
    "gripper2k5_untuned": [
        (r"^energy-bounding observer never below 2 samples' cost",
         "the coarse-velocity cause of pedal1k_untuned's row, on a second untuned device: 4096 counts at "
         "2.5 kHz give omega_hat = 0 in 66 % of the moving samples; the observer reaches -0.66 mJ against "
         "-0.067 mJ; the operator stays passive"),
    ],
    "pedal1k_untuned": [
        (r"^energy-bounding observer never below 3 samples' cost",
         "a real finding on an untuned device, the same as linear3k_untuned's: the 2000-count encoder at 1 kHz "
         "reads omega_hat = 0 in most samples of the release, eq. 11 leaves the motor on where P = 0, and the "
         "observer falls to -0.251 J against 3 samples' cost at the reference torque (-0.079 J). With 20000 "
         "counts (-0.019 J against -0.033) or a 50 Hz velocity filter (-0.015 against -0.037) the floor holds; "
         "the operator stays passive"),
    ],
    "wrist8k_untuned": [
        (r"^energy-bounding observer never below 4 samples' cost",
         "the coarse-velocity cause of pedal1k_untuned's row on a fourth untuned device, written after this "
         "finding and not tuned: 8192 counts at 8 kHz read omega_hat = 0 in 75 % of the moving samples; the "
         "observer reaches -1.51 mJ against the floor of -0.27 mJ; with 81920 counts (-0.22 against -0.29) or a "
         "100 Hz velocity filter (-0.19 against -0.29) the floor holds; the operator stays passive"),
    ],
    "pinch1500_untuned": [
        (r"^energy bounding keeps the operator passive on the active spring$",
         "written for the final review and not tuned: a 1.5 kHz linear device, d = 1 + 0.25 ms, 150 us current "
         "loop. The operator's work dips to -0.49 mJ (net -0.11 mJ at the end) while the energy-bounding observer "
         "stays within its own floor (-0.78 mJ against 3 samples' cost, -2.4 mJ: that row agrees). Eq. 11 bounds "
         "what the motor returns by the observer, so an observer allowed below 0 lets the operator gain up to that "
         "deficit; this row predicts strict passivity (1e-9 of the ledger) and so contradicts the floor row on a "
         "delayed device. The bound to test is the operator's gain against the observer's deficit, not derived yet"),
    ],
    "softhand_bench": [
        (r"^energy bounding keeps the operator passive on the active spring$",
         "a real finding: the paper's observer (sec. 4.1) credits the brake at the speed before it engaged (it "
         "pairs the torques held over [kT, (k+1)T) with omega_hat(k)); with the 5 N m/rad hand the brake stops "
         "the shaft within the sample, E ends at 0 while the motor put 31.0 mJ in and the brake took 27.2 mJ "
         "out. observer = \"displacement\" is passive (tests/test_energy_bounding_observer.py)"),
    ],
}


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_no_verdict_disagrees(path):
    run = _run_or_fail(path)
    known = KNOWN_DISAGREEMENTS.get(path.stem, [])
    bad, seen = [], set()
    for v in run.verdicts:
        if v.status != "disagree":
            continue
        hit = [pat for pat, _ in known if re.search(pat, v.name)]
        seen.update(hit)
        if not hit:
            bad.append(f"{v.name}: predicted {v.predicted!r}, measured {v.measured!r} ({v.tolerance})")
    if bad:
        pytest.fail(f"{path.name}: {len(bad)} of {len(run.verdicts)} verdicts disagree:\n  " + "\n  ".join(bad))
    fixed = [pat for pat, _ in known if pat not in seen]
    assert not fixed, f"{path.name}: these known disagreements agree now, remove them from the list: {fixed}"


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_not_applicable_verdicts_say_why(path):
    run = _run_or_fail(path)
    skipped = [v for v in run.verdicts if v.status == "not_applicable"]
    vague = [f"{v.name}: {v.reason!r}" for v in skipped if not (v.reason.strip() and names_number_or_field(v.reason))]
    if vague:
        pytest.fail(f"{path.name}: {len(vague)} of {len(skipped)} not-applicable verdicts give no number or field:\n  "
                    + "\n  ".join(vague))
