"""Fuzz the CLI contract with mutated specs from ``analyses/`` (in-process).

The contract for ``bounds``, ``simulate`` and ``validate``, whatever the input:

- the exit code is 0, 1 or 2 (1 only from ``validate``: a real disagreement);
- exit code 2 comes with exactly one line on stderr, ``error: ...``, that names where the bad
  value came from: the spec file and the mutated field (or the flag);
- no traceback (no exception other than a clean return escapes ``main``);
- no NaN or infinity where a number is promised (JSON ``null`` only where the value does not
  apply), and no ``nan`` in the text output;
- the resident memory of the process grows by less than :data:`MEMORY_BOUND` during a call, and
  each call returns within :data:`TIME_BOUND` seconds.

Mutations: a field set to a hostile value (zero, negative, 1e308, 1e-300, subnormal, huge
integers, NaN, infinity, strings, booleans, arrays, tables), a field deleted, an unknown field
added, a value nested deeply, a UTF-8 byte-order mark. The number of examples and the time are
bounded so that the whole file runs well under a minute.
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import threading
import time
from pathlib import Path
from typing import Any

import psutil
import pytest
import tomli_w
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from stabkit.cli.main import main

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

ANALYSES = Path(__file__).resolve().parents[1] / "analyses"
SPECS = sorted(ANALYSES.glob("*.toml"))
#: The lightest spec: ``validate`` on it takes seconds, so it is the one validated.
VALIDATE_SPEC = ANALYSES / "desktop1khz.toml"

MEMORY_BOUND = 2 * 2**30  # bytes of RSS growth during one call
TIME_BOUND = 60.0  # seconds for one call (validate included)

HOSTILE: list[Any] = [
    0, -1, -0.0, 1e308, -1e308, 1e-300, 5e-324, 10**12, -(2**63), 2**63 - 1,
    math.nan, math.inf, -math.inf, "x", "", True, [], [1.0, 2.0], {"x": 1},
]


def _leaves(table: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = []
    for key, value in table.items():
        if isinstance(value, dict):
            out.extend(_leaves(value, prefix + (key,)))
        else:
            out.append(prefix + (key,))
    return out


def _tables(table: dict[str, Any], prefix: tuple[str, ...] = ()) -> list[tuple[str, ...]]:
    out = [prefix] if prefix else []
    for key, value in table.items():
        if isinstance(value, dict):
            out.extend(_tables(value, prefix + (key,)))
    return out


PARSED = {p: tomllib.loads(p.read_text(encoding="utf-8")) for p in SPECS}


class _PeakRSS:
    """Sample the process's resident memory in a thread while a call runs."""

    def __init__(self) -> None:
        self.proc = psutil.Process()
        self.base = self.proc.memory_info().rss
        self.peak = self.base
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(0.01):
            self.peak = max(self.peak, self.proc.memory_info().rss)

    def __enter__(self) -> "_PeakRSS":
        self._thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self.proc.memory_info().rss)


def _call(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    t0 = time.monotonic()
    with _PeakRSS() as rss, contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    elapsed = time.monotonic() - t0
    assert rss.peak - rss.base < MEMORY_BOUND, f"{argv}: RSS grew by {(rss.peak - rss.base) / 2**30:.2f} GiB"
    assert elapsed < TIME_BOUND, f"{argv}: took {elapsed:.0f} s"
    return code, out.getvalue(), err.getvalue()


def _finite_or_null(obj: Any, where: str = "") -> None:
    """Every number in a JSON document is finite (json.loads turns NaN/Infinity into floats)."""
    if isinstance(obj, float):
        assert math.isfinite(obj), f"non-finite number at {where}"
    elif isinstance(obj, dict):
        for k, v in obj.items():
            _finite_or_null(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            _finite_or_null(v, f"{where}[{i}]")


def _check_error_line(err: str, names: list[str]) -> None:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one error line, got {len(lines)}:\n{err}"
    line = lines[0]
    assert line.startswith("error: "), line
    assert "Traceback" not in line, line
    missing = [n for n in names if n not in line]
    assert not missing, f"error line does not name {missing}: {line}"


def _check_simulate_json(text: str) -> None:
    summary = json.loads(text)
    _finite_or_null(summary, "simulate")
    for key in ("stable", "diverged"):
        assert isinstance(summary[key], bool), f"{key} = {summary[key]!r}"
    if summary["passive"] is None:  # passivity not measurable: the summary must say why
        reasons = [v for k, v in summary.items() if "reason" in k and isinstance(v, str) and v]
        assert reasons, f"passive is null without a reason: {summary}"
        assert summary["diverged"] or not summary["stable"], "unmeasurable passivity on a run called stable"
    else:
        assert isinstance(summary["passive"], bool)
    if not summary["diverged"]:
        assert isinstance(summary["ledger_error"], float | int), summary["ledger_error"]
        assert isinstance(summary["min_operator_work"], float | int)


def _mutate(data: st.DataObject, spec: Path) -> tuple[str, str, list[str]]:
    """One mutated spec text, a label for it, and the names its error line must mention."""
    doc = json.loads(json.dumps(PARSED[spec], allow_nan=True))  # deep copy
    kind = data.draw(st.sampled_from(["set", "set", "scale", "scale", "scale", "float", "delete", "unknown", "nest", "bom"]),
                     label="kind")
    if kind == "bom":
        return "\ufeff" + spec.read_text(encoding="utf-8"), "bom", []
    if kind == "unknown":
        table = data.draw(st.sampled_from(_tables(doc)), label="table")
        node = doc
        for k in table:
            node = node[k]
        node["surplus_field"] = 1.0
        return tomli_w.dumps(doc), f"unknown in {table}", [spec.name, "surplus_field"]
    path = data.draw(st.sampled_from(_leaves(doc)), label="path")
    node = doc
    for k in path[:-1]:
        node = node[k]
    key = path[-1]
    if kind == "delete":
        del node[key]
        return tomli_w.dumps(doc), f"delete {path}", [spec.name, key]
    if kind == "nest":
        depth = data.draw(st.sampled_from([2, 60, 1000, 5000]), label="depth")
        node[key] = 0.0  # placeholder, replaced by raw text below
        text = tomli_w.dumps(doc)
        marker = f"{key} = 0.0"
        nested = f"{key} = " + "{ x = " * depth + "1" + " }" * depth
        assert marker in text
        return text.replace(marker, nested, 1), f"nest {path} x{depth}", [spec.name]
    if kind == "scale":  # a plausible other device: mostly valid, so that the runs themselves are fuzzed
        if isinstance(node[key], bool) or not isinstance(node[key], (int, float)):
            return tomli_w.dumps(doc), f"unchanged {path}", [spec.name]
        factor = data.draw(st.sampled_from([0.01, 0.1, 0.5, 2.0, 10.0, 100.0, -1.0]), label="factor")
        value = node[key] * factor
        node[key] = type(node[key])(value) if isinstance(node[key], int) else value
        return tomli_w.dumps(doc), f"{path} x {factor}", [spec.name, key]
    if kind == "float":
        value = data.draw(st.floats(allow_nan=True, allow_infinity=True), label="value")
    else:
        value = data.draw(st.sampled_from(HOSTILE), label="value")
    node[key] = value
    return tomli_w.dumps(doc), f"{path} = {value!r}", [spec.name, key]


def _write(tmp: Path, spec: Path, text: str) -> Path:
    out = tmp / spec.name
    out.write_text(text, encoding="utf-8")
    return out


FUZZ = settings(max_examples=80, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FUZZ
@given(data=st.data())
def test_bounds_and_simulate_keep_the_contract(tmp_path_factory: pytest.TempPathFactory, data: st.DataObject) -> None:
    spec = data.draw(st.sampled_from(SPECS), label="spec")
    text, label, names = _mutate(data, spec)
    path = _write(tmp_path_factory.mktemp("fuzz"), spec, text)
    code, out, err = _call(["bounds", str(path), "--json"])
    event(f"bounds exit {code}")
    assert code in (0, 2), f"{label}: bounds exit {code}\n{err}"
    if code == 2:
        _check_error_line(err, names)
        # a refused spec is refused by simulate too, with the same one line
        code, out, err = _call(["simulate", str(path), "--scenario", "virtual-wall", "--json"])
        assert code == 2, f"{label}: bounds refused the spec, simulate exit {code}"
        _check_error_line(err, names)
        return
    _finite_or_null(json.loads(out), "bounds")
    code, out, err = _call(["bounds", str(path)])
    assert code == 0 and "nan" not in out.lower(), f"{label}: text bounds\n{out}"
    try:
        scenarios = sorted(tomllib.loads(text.lstrip("\ufeff")).get("scenarios", {}))
    except (tomllib.TOMLDecodeError, RecursionError):
        scenarios = []
    if not scenarios:
        return
    scenario = data.draw(st.sampled_from(scenarios), label="scenario")
    code, out, err = _call(["simulate", str(path), "--scenario", scenario, "--json"])
    event(f"simulate exit {code}")
    assert code in (0, 2), f"{label}: simulate exit {code}\n{err}"
    if code == 2:
        _check_error_line(err, [spec.name])
    else:
        _check_simulate_json(out)


FLAG_VALUES = ["1e308", "-1e308", "1e-300", "5e-324", "0", "-1", "1e12", "nan", "inf", "x", ""]


@settings(max_examples=40, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(flag=st.sampled_from(["--J", "--b", "--T", "--delay", "--coulomb", "--counts-per-rev", "--K", "--B"]),
       value=st.sampled_from(FLAG_VALUES))
def test_bounds_flags_keep_the_contract(flag: str, value: str) -> None:
    code, out, err = _call(["bounds", flag, value, "--json"])
    assert code in (0, 2), f"bounds {flag} {value}: exit {code}\n{err}"
    if code == 2:
        _check_error_line(err, [flag])
    else:
        _finite_or_null(json.loads(out), "bounds")


@settings(max_examples=10, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.too_slow])
@given(value=st.sampled_from(["1e308", "1e9", "1e-9", "0", "-1", "nan", "x"]))
def test_simulate_duration_flag_keeps_the_contract(value: str) -> None:
    code, out, err = _call(["simulate", "--scenario", "virtual-wall", "--duration", value, "--json"])
    assert code in (0, 2), f"simulate --duration {value}: exit {code}\n{err}"
    if code == 2:
        _check_error_line(err, ["--duration"])
    else:
        _check_simulate_json(out)


@settings(max_examples=8, deadline=None, derandomize=True, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_validate_keeps_the_contract(tmp_path_factory: pytest.TempPathFactory, data: st.DataObject) -> None:
    text, label, names = _mutate(data, VALIDATE_SPEC)
    path = _write(tmp_path_factory.mktemp("fuzz"), VALIDATE_SPEC, text)
    code, out, err = _call(["validate", str(path), "--json", "--quiet"])
    event(f"validate exit {code}")
    assert code in (0, 1, 2), f"{label}: validate exit {code}\n{err}"
    if code == 2:
        _check_error_line(err, names)
    else:
        _finite_or_null(json.loads(out), "validate")


def test_the_fuzzer_sees_every_spec() -> None:
    """The fuzz draws from every spec in analyses/ (a new device is fuzzed without a code change)."""
    assert VALIDATE_SPEC in SPECS and len(SPECS) >= 2
    assert all(_leaves(PARSED[p]) for p in SPECS)
    assert os.path.basename(VALIDATE_SPEC) == "desktop1khz.toml"
