"""Check a device's analytic limits against simulation from its own test suite.

A pytest plugin (registered through the ``pytest11`` entry point
``stabkit.testing``, so installing stabkit is enough) and two plain helpers::

    def test_my_knob_is_stable(stabkit_validate):
        run = stabkit_validate("specs/knob.toml")
        assert run.all_agree, run.summary()

* ``stabkit_validate(spec)`` runs :func:`stabkit.validation.run.validate`
  (the checks of ``stabkit validate``, no progress bar) and returns a
  :class:`ValidationResult`; ``summary()`` lists the disagreeing verdicts.
* ``stabkit_bounds(spec, K=None, B=0.0)`` returns the analytic limits
  ``stabkit bounds`` prints (:func:`spec_bounds`, which calls
  :func:`stabkit.analysis.bounds.spec_bounds`: the brake's drag, the delays
  and the motor's current loop included), e.g. to assert that a wall stays
  below ``stable_K_max``.
* :func:`assert_validates` does the same as the first outside fixtures,
  raising ``AssertionError`` with the summary.

A spec is a :class:`~stabkit.spec.Spec` or a path; a relative path is taken
relative to the folder of the test file that asks for it (not the rootdir or
the working directory), like data files kept next to the tests. Validating a
spec takes seconds to tens of seconds, so results are cached per spec content
for the life of the Python process (one pytest session); editing the file
runs it again. A bad spec fails the test with the one-line
:class:`~stabkit.errors.SpecError` message instead of a traceback.

Importing this module is cheap (numba, scipy and the simulator are imported
only when a spec is validated), since pytest loads it in every session.
"""
from __future__ import annotations

import functools
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Union

import pytest

from .errors import StabkitError

if TYPE_CHECKING:  # the heavy imports stay lazy at run time
    from .analysis.bounds import DeviceBounds
    from .spec import Spec
    from .validation.run import ValidationRun
    from .validation.verdict import Verdict

SpecLike = Union["Spec", str, "os.PathLike[str]"]

__all__ = ["ValidationResult", "validate_spec", "assert_validates", "spec_bounds", "clear_cache"]

# repr(spec) -> ValidationResult. The key is the whole validated spec (hardware,
# scenarios and source), so a spec changed with ``Spec.replace_hardware`` or an
# edited file is validated again.
_CACHE: dict[str, "ValidationResult"] = {}


class ValidationResult:
    """The verdicts of one spec, readable in a failing test.

    Attributes
    ----------
    run : ValidationRun
        What :func:`stabkit.validation.run.validate` returned (``run.runs``
        holds the scenario simulations).
    spec : Spec
    verdicts : tuple of Verdict
    disagreements : tuple of Verdict
        The verdicts whose measurement misses the prediction.
    all_agree : bool
    """

    def __init__(self, run: "ValidationRun"):
        self.run = run
        self.spec = run.spec
        self.verdicts = tuple(run.verdicts)
        self.disagreements = tuple(v for v in self.verdicts if not v.agree)
        self.all_agree = not self.disagreements

    def summary(self, verbose: bool = False) -> str:
        """A multi-line text: one header line, then every disagreeing verdict.

        Each verdict shows its name, predicted and measured value (with the
        relative difference when both are numbers), the tolerance and how it
        was measured. ``verbose`` lists the agreeing verdicts too.

        Parameters
        ----------
        verbose : bool
            List every verdict, not only the disagreeing ones.

        Returns
        -------
        str
            The header names the spec and counts the disagreements among the
            applicable verdicts (or summarises them when all agree).
        """
        from .validation.formatting import verdict_summary

        bad = len(self.disagreements)
        n = sum(v.status != "not_applicable" for v in self.verdicts)
        where = f"{self.spec.name} ({self.spec.source})"
        # not-applicable rows are neither agreement nor disagreement (as in `stabkit validate`)
        head = f"{where}: {bad} of {n} verdicts disagree" if bad else f"{where}: {verdict_summary(self.verdicts)}"
        shown = self.verdicts if verbose else self.disagreements
        return "\n".join([head] + [_verdict_text(v) for v in shown])

    def as_dict(self) -> dict[str, Any]:
        """The JSON form of ``stabkit validate --json``.

        Returns
        -------
        dict
            :meth:`ValidationRun.as_dict <stabkit.validation.run.ValidationRun.as_dict>`:
            spec, all_agree, n_verdicts, n_disagree and the verdict rows.
        """
        return self.run.as_dict()

    def _repr_html_(self) -> str:
        return self.run._repr_html_()

    def __str__(self) -> str:
        return self.summary()

    def __repr__(self) -> str:
        # Short: pytest prints it in the "where" line of a failed assert.
        from .validation.formatting import verdict_summary

        return f"<ValidationResult {self.spec.name}: {verdict_summary(self.verdicts)}>"


def _value_text(value: Any, unit: str) -> str:
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        value = value.item()
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and math.isnan(value):
            return "nan (no value)"
        return f"{value:.6g} {unit}".rstrip()
    return str(value)


def _verdict_text(v: "Verdict") -> str:
    mark = "ok" if v.agree else "DISAGREES"
    lines = [f"  {mark}: {v.name}",
             f"      predicted: {_value_text(v.predicted, v.unit)}",
             f"      measured:  {_value_text(v.measured, v.unit)}{_off_by(v.predicted, v.measured)}",
             f"      tolerance: {v.tolerance}"]
    if v.detail:
        lines.append(f"      how:       {v.detail}")
    return "\n".join(lines)


def _off_by(predicted: Any, measured: Any) -> str:
    try:
        p, m = float(predicted), float(measured)
    except (TypeError, ValueError):
        return ""
    if isinstance(predicted, bool) or not (math.isfinite(p) and math.isfinite(m)) or p == 0:
        return ""
    return f" ({100 * (m - p) / abs(p):+.3g} % off)"


def _caller_folder(depth: int) -> Path:
    """Folder of the file that called the public helper (the working directory in a REPL)."""
    f = sys._getframe(depth + 1).f_globals.get("__file__")
    return Path(f).resolve().parent if f else Path.cwd()


def _load(spec: SpecLike, base: str | os.PathLike[str] | None) -> "Spec":
    from .spec import Spec, load_spec

    if isinstance(spec, Spec):
        return spec
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(f"expected a stabkit Spec or a path to a spec file, got {type(spec).__name__}")
    path = Path(spec).expanduser()
    if not path.is_absolute() and base is not None:
        path = Path(base) / path
    return load_spec(path)


def validate_spec(spec: SpecLike, *, base: str | os.PathLike[str] | None = None,
                  cache: bool = True) -> ValidationResult:
    """Validate ``spec`` (no progress bar) and return its :class:`ValidationResult`.

    Parameters
    ----------
    spec : Spec or path
        A relative path is taken relative to ``base``.
    base : path, optional
        Folder for relative paths; default: the folder of the calling file.
    cache : bool
        Reuse an earlier result of the same spec in this process; False runs
        the checks again (and caches the new result).

    Returns
    -------
    ValidationResult
        The verdicts (``all_agree``, ``disagreements``, ``summary()``).

    Raises
    ------
    SpecError
        The file is missing or not a valid spec.
    TypeError
        ``spec`` is neither a Spec nor a path.
    """
    if base is None:
        base = _caller_folder(1)
    return _validate(spec, base, cache)


def _validate(spec: SpecLike, base: str | os.PathLike[str] | None, cache: bool) -> ValidationResult:
    from .validation import run as validation_run  # looked up at call time (tests may stub it)

    loaded = _load(spec, base)
    key = repr(loaded)
    if not cache or key not in _CACHE:
        _CACHE[key] = ValidationResult(validation_run.validate(loaded, progress=False))
    return _CACHE[key]


def clear_cache() -> None:
    """Forget every cached validation."""
    _CACHE.clear()


def assert_validates(spec: SpecLike, *, base: str | os.PathLike[str] | None = None,
                     cache: bool = True) -> ValidationResult:
    """Validate ``spec``; ``AssertionError`` with the summary if any verdict disagrees.

    Same arguments as :func:`validate_spec` (relative paths: from the calling
    file's folder unless ``base`` is given). Returns the result when every
    verdict agrees.

    Parameters
    ----------
    spec, base, cache
        As in :func:`validate_spec`.

    Returns
    -------
    ValidationResult
        Only when every verdict agrees.

    Raises
    ------
    AssertionError
        Some verdict disagrees; the message is :meth:`ValidationResult.summary`.
    SpecError
        The file is missing or not a valid spec.
    """
    if base is None:
        base = _caller_folder(1)
    result = _validate(spec, base, cache)
    if not result.all_agree:
        raise AssertionError(result.summary())
    return result


def spec_bounds(spec: SpecLike, K: float | None = None, B: float = 0.0, *,
                base: str | os.PathLike[str] | None = None) -> "DeviceBounds":
    """The analytic limits of the spec, as ``stabkit bounds`` prints them.

    :func:`stabkit.analysis.bounds.spec_bounds` of the loaded spec: the
    ``[device]`` with the brake's always-on viscous drag added to ``b``, its
    whole and fractional delay, the motor's ``current_lag``, the encoder, and
    the ``configurations`` headline (``stabkit bounds --json`` is its
    ``as_dict()`` plus those configurations). ``K`` and ``B`` are the wall
    (``K`` only for ``b_min``, ``brake_damping_min`` and the wall the brake's
    damping is sized for).

    Parameters
    ----------
    spec : Spec or path
        A relative path is taken relative to ``base``.
    K : float, optional
        Wall stiffness [N m/rad].
    B : float
        Wall damping [N m s/rad], any sign.
    base : path, optional
        Folder for relative paths; default: the folder of the calling file.

    Returns
    -------
    DeviceBounds
        ``passive_K_max``, ``stable_K_max`` [N m/rad], ``b_min`` [N m s/rad]...,
        ``configurations``.

    Raises
    ------
    SpecError
        The file is missing or not a valid spec.
    InputError
        ``K`` or ``B`` out of range.
    """
    from .analysis import bounds

    if base is None:
        base = _caller_folder(1)
    # the CLI's own entry point, so the helper cannot drift from `stabkit bounds` again
    return bounds.spec_bounds(_load(spec, base), K=K, B=B)


# ----------------------------------------------------------------------------- pytest plugin
def _one_line_failures(func: Callable[..., Any]) -> Callable[..., Any]:
    """Turn a StabkitError (bad spec, bad value) into a failed test without a traceback."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except StabkitError as exc:
            message = str(exc)
        # outside the except block: no "During handling of the above exception" chain
        pytest.fail(message, pytrace=False)

    return wrapper


@pytest.fixture
def stabkit_validate(request: pytest.FixtureRequest) -> Callable[..., ValidationResult]:
    """``stabkit_validate(spec, cache=True)``: validate a spec (path or Spec), return the result.

    Relative paths are taken from the folder of the test file. Results are
    cached per spec for the session.
    """
    folder = request.path.parent

    def _run(spec: SpecLike, *, cache: bool = True) -> ValidationResult:
        return _validate(spec, folder, cache)

    return _one_line_failures(_run)


@pytest.fixture
def stabkit_bounds(request: pytest.FixtureRequest) -> Callable[..., "DeviceBounds"]:
    """``stabkit_bounds(spec, K=None, B=0.0)``: the analytic limits ``stabkit bounds`` prints (:func:`spec_bounds`)."""
    folder = request.path.parent

    def _bounds(spec: SpecLike, K: float | None = None, B: float = 0.0) -> "DeviceBounds":
        return spec_bounds(spec, K, B, base=folder)

    return _one_line_failures(_bounds)


def pytest_report_header(config: pytest.Config) -> str:
    from . import __version__

    return f"stabkit {__version__}: fixtures stabkit_validate, stabkit_bounds (plugin stabkit.testing)"
