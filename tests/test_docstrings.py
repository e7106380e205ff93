"""Every public function and method documents its Parameters and Returns (numpydoc).

After python-control's ``docstrings_test.py``: walk the public modules of the
library, take each public function, class and method defined there, and
check that its docstring has a ``Parameters`` section when it takes
arguments and a ``Returns`` (or ``Yields``) section when it returns
something. Every public callable is held to it: a new one without those
sections fails the test. The examples in the docstrings of the main entry points run as doctests.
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
    assert _all_problems() == {}, "document these (numpydoc: Parameters, Returns)"


def _summary_only(x: float) -> float:
    """A one-line summary, no sections."""
    return x


def _documented(x: float) -> float:
    """Twice x.

    Parameters
    ----------
    x : float

    Returns
    -------
    float
    """
    return 2 * x


def _no_doc() -> None:
    pass


def test_the_check_flags_missing_sections():
    assert _problems(_summary_only) == ["no Parameters", "no Returns"]
    assert _problems(_no_doc) == ["no docstring"]
    assert _problems(_documented) == []


def test_the_walk_sees_the_main_entry_points():
    names = {q for q, _ in _public_callables()}
    for q in ("stabkit.analysis.passivity.passive_K_max", "stabkit.analysis.stability.stability_boundary",
              "stabkit.simulation.simulate.simulate", "stabkit.spec.loader.load_spec",
              "stabkit.validation.run.validate", "stabkit.models.actuators.Device"):
        assert q in names


DOCTEST_MODULES = ["stabkit.analysis.passivity", "stabkit.analysis.stability", "stabkit.analysis.brake_damping",
                   "stabkit.analysis.bounds", "stabkit.analysis.limit_cycles", "stabkit.models.transfer",
                   "stabkit.simulation.measure", "stabkit.spec.loader",
                   "stabkit.validation.formatting", "stabkit.validation.verdict"]


@pytest.mark.parametrize("name", DOCTEST_MODULES)
def test_docstring_examples_run(name):
    mod = importlib.import_module(name)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0
