"""Every public function and method documents its Parameters and Returns (numpydoc).

After python-control's ``docstrings_test.py``: walk the public modules of the
library, take each public function, class and method defined there, and
check that its docstring has a ``Parameters`` section when it takes
arguments and a ``Returns`` (or ``Yields``) section when it returns
something. ``PENDING`` lists what is not documented yet; it may only shrink
(an entry that is now documented fails the test too, so it gets removed).
The examples in the docstrings of the main entry points run as doctests.
"""
from __future__ import annotations

import doctest
import importlib
import inspect
import pkgutil

import pytest

PACKAGES = ["stabkit.analysis", "stabkit.simulation", "stabkit.spec", "stabkit.models", "stabkit.validation",
            "stabkit.testing"]
# numba kernels and private modules are not public API
SKIP_MODULES = ("kernel_",)

# Not documented yet. The simulation package is being rewritten by another change.
PENDING = {
    "stabkit.validation.applicability.not_applicable_verdicts",
    "stabkit.validation.linear_checks.growth_rates",
    "stabkit.validation.linear_checks.simulated_stability_limit",
    "stabkit.validation.paper_checks.energy_bounding_verdicts",
    "stabkit.validation.paper_checks.fig8_sequence",
    "stabkit.validation.paper_checks.one_sample_bound",
    "stabkit.validation.passivity_checks.passivity_verdicts",
    "stabkit.validation.passivity_checks.random_motions",
    "stabkit.validation.run.ValidationRun.as_dict",
    "stabkit.validation.run.check_practical",
    "stabkit.validation.run.validation_tasks",
    "stabkit.validation.study.Study.run",
    "stabkit.validation.study.paper_scenarios",
    "stabkit.validation.study.run_study",
}


def _modules():
    for name in PACKAGES:
        mod = importlib.import_module(name)
        yield mod
        for info in pkgutil.iter_modules(getattr(mod, "__path__", [])):
            if not info.name.startswith("_") and not info.name.startswith(SKIP_MODULES):
                yield importlib.import_module(f"{name}.{info.name}")


def _public_callables():
    """(qualified name, callable) of every public function, class and method."""
    seen = set()
    for mod in _modules():
        names = getattr(mod, "__all__", None) or [n for n in vars(mod) if not n.startswith("_")]
        for name in names:
            obj = getattr(mod, name, None)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)) or obj.__module__ != mod.__name__:
                continue  # re-exports are checked where they are defined
            qual = f"{obj.__module__}.{obj.__qualname__}"
            if qual in seen:
                continue
            seen.add(qual)
            yield qual, obj
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if not attr.startswith("_") and inspect.isfunction(member):
                        yield f"{qual}.{attr}", member


def _problems(obj) -> list[str]:
    doc = inspect.getdoc(obj) or ""
    if not doc:
        return ["no docstring"]
    if inspect.isclass(obj):
        return []
    out = []
    sig = inspect.signature(obj)
    args = [p for p in sig.parameters if p not in ("self", "cls")]
    if args and "Parameters" not in doc:
        out.append("no Parameters")
    if sig.return_annotation not in (None, "None") and "Returns" not in doc and "Yields" not in doc:
        out.append("no Returns")
    return out


def _all_problems() -> dict[str, list[str]]:
    return {q: p for q, obj in _public_callables() if (p := _problems(obj))}


def test_public_api_has_numpydoc_docstrings():
    found = _all_problems()
    new = {q: p for q, p in found.items() if q not in PENDING}
    assert new == {}, "document these (numpydoc: Parameters, Returns)"


def test_pending_list_only_shrinks():
    found = _all_problems()
    assert sorted(q for q in PENDING if q not in found) == [], "documented now: remove from PENDING"


def test_the_walk_sees_the_main_entry_points():
    names = {q for q, _ in _public_callables()}
    for q in ("stabkit.analysis.passivity.passive_K_max", "stabkit.analysis.stability.stability_boundary",
              "stabkit.simulation.simulate.simulate", "stabkit.spec.loader.load_spec",
              "stabkit.validation.run.validate", "stabkit.models.actuators.Device"):
        assert q in names


DOCTEST_MODULES = ["stabkit.analysis.passivity", "stabkit.analysis.stability", "stabkit.analysis.brake_damping",
                   "stabkit.analysis.bounds", "stabkit.models.transfer", "stabkit.spec.loader",
                   "stabkit.validation.formatting", "stabkit.validation.verdict"]


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_docstring_examples_run(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
