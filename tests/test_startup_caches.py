"""Start-up caches: the shipped describing-function closed forms, the formula and Jury caches.

The closed forms of :mod:`stabkit.analysis.describing` are printed once from
their sympy derivation into ``stabkit/analysis/_describing_forms.py``; here
they are re-derived and compared with the shipped text, and checked against
the defining first-harmonic integrals computed by quadrature. The report's
formulas go through :mod:`stabkit.disk_cache`: a corrupt, foreign or
unwritable cache must give the same formulas as a fresh derivation. The Jury
conditions of :mod:`stabkit.analysis.stability` go through the same cache as
integer polynomial terms: read back, they must equal the sympy conditions.
"""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import quad

from stabkit.analysis import describing as D
from stabkit import disk_cache
from stabkit.report import formulas as FM

ROOT = Path(__file__).resolve().parents[1]


def test_shipped_closed_forms_are_the_sympy_derivation():
    shipped = (ROOT / "stabkit" / "analysis" / "_describing_forms.py").read_text()
    assert shipped == D.closed_forms_module_text(), "regenerate with python -m stabkit.analysis.describing"


def _b1(y, kinks=()):
    """(1/pi) int_0^2pi y(t) sin t dt, by quadrature (the definition, not the closed form)."""
    return quad(lambda t: y(t) * math.sin(t), 0.0, 2 * math.pi, limit=200, points=kinks or None)[0] / math.pi


@pytest.mark.parametrize("u", [-0.9, -0.3, 0.0, 0.4, 0.95])
def test_step_forms_against_quadrature(u):
    cf = D._closed_forms()
    h = 0.7
    step = lambda t: h if math.sin(t) > u else 0.0  # noqa: E731
    assert cf["step_b1"](u, h) == pytest.approx(_b1(step), abs=1e-7)
    mean = quad(step, 0, 2 * math.pi, points=[math.asin(u) % (2 * math.pi), math.pi - math.asin(u)], limit=200)[0]
    assert cf["step_mean"](u, h) == pytest.approx(mean / (2 * math.pi), abs=1e-7)


@pytest.mark.parametrize("x", [0.1, 0.5, 0.99])
def test_saturation_and_hysteresis_forms_against_quadrature(x):
    cf = D._closed_forms()
    sat = lambda t: max(-x, min(x, math.sin(t)))  # noqa: E731 (A = 1, breakpoint x)
    a = math.asin(x)
    assert cf["sat"](x) == pytest.approx(_b1(sat, (a, math.pi - a, math.pi + a, 2 * math.pi - a)), abs=1e-7)
    M, t1 = 1.3, math.asin(x)
    relay = lambda t: M if t1 <= t % (2 * math.pi) < math.pi + t1 else -M  # noqa: E731
    a1 = quad(lambda t: relay(t) * math.cos(t), t1, t1 + 2 * math.pi, points=[math.pi + t1], limit=200)[0] / math.pi
    assert cf["hyst_a1"](M, x) == pytest.approx(a1, abs=1e-7)
    assert cf["hyst_b1"](M, x) == pytest.approx(
        quad(lambda t: relay(t) * math.sin(t), t1, t1 + 2 * math.pi, points=[math.pi + t1], limit=200)[0] / math.pi,
        abs=1e-7)


def test_describing_functions_do_not_import_sympy():
    code = ("import sys; import stabkit.analysis.describing as d; d.saturation_df(2.0, 1.0); "
            "d.brake_rendering_gain(1 + 1j); d.quantizer_df(3.0, 1.0); d.relay_df(2.0, 1.0, hysteresis=0.5); "
            "print('sympy' in sys.modules)")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.strip() == "False"


@pytest.fixture
def fresh():
    """The formulas derived without any cache (the reference)."""
    return [(f.name, f.mathml, f.source) for f in FM._derive(1, True, True)]


def _rows(fs):
    return [(f.name, f.mathml, f.source) for f in fs]


def test_cache_hit_serves_the_derivation_without_deriving(tmp_path, monkeypatch, fresh):
    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path))
    assert _rows(FM.formulas(1, True, True)) == fresh
    files = list(tmp_path.glob("formulas-*.json"))
    assert len(files) == 1 and not list(tmp_path.glob("*.tmp"))
    monkeypatch.setattr(FM, "_derive", lambda *a: pytest.fail("derived again despite a valid cache entry"))
    assert _rows(FM.formulas(1, True, True)) == fresh


@pytest.mark.parametrize("content", ["", "{not json", json.dumps({"key": "other", "value": []}),
                                     json.dumps({"key": None}), json.dumps([1, 2]), "\udcff"])
def test_corrupt_cache_file_falls_back_and_is_repaired(tmp_path, monkeypatch, fresh, content):
    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path))
    FM.formulas(1, True, True)
    (path,) = tmp_path.glob("formulas-*.json")
    path.write_bytes(content.encode("utf-8", "surrogateescape"))
    assert _rows(FM.formulas(1, True, True)) == fresh
    assert json.loads(path.read_text())["value"] == [list(r) for r in fresh]  # rewritten


def test_wrong_shape_in_a_matching_entry_is_recomputed(tmp_path, monkeypatch, fresh):
    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path))
    FM.formulas(1, True, True)
    (path,) = tmp_path.glob("formulas-*.json")
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({"key": doc["key"], "value": [["only", "two"]]}))
    assert _rows(FM.formulas(1, True, True)) == fresh


def test_unwritable_cache_dir_still_gives_the_formulas(tmp_path, monkeypatch, fresh):
    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path / "stabkit"))

    def denied(*a, **k):  # what a read-only directory gives (chmod does not stop root, who runs CI here)
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(disk_cache.tempfile, "mkstemp", denied)
    assert _rows(FM.formulas(1, True, True)) == fresh
    assert list((tmp_path / "stabkit").iterdir()) == []


def test_cache_dir_that_is_a_file_still_gives_the_formulas(tmp_path, monkeypatch, fresh):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("STABKIT_CACHE_DIR", str(blocker))  # mkdir and writes fail, as on a read-only disk
    assert _rows(FM.formulas(1, True, True)) == fresh
    assert blocker.read_text() == "not a directory"


def test_failed_write_leaves_no_temporary_file(tmp_path, monkeypatch, fresh):
    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path))

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(disk_cache.os, "replace", boom)
    assert _rows(FM.formulas(1, True, True)) == fresh
    assert list(tmp_path.iterdir()) == []


def test_cache_off_and_key_follows_sources(tmp_path, monkeypatch, fresh):
    monkeypatch.setenv("STABKIT_CACHE_DIR", "")
    assert disk_cache.cache_dir() is None
    assert _rows(FM.formulas(1, True, True)) == fresh
    a = tmp_path / "a.py"
    a.write_text("x = 1")
    k1 = disk_cache.cache_key("f", [1], [a])
    a.write_text("x = 2")
    assert disk_cache.cache_key("f", [1], [a]) != k1
    assert disk_cache.cache_key("f", [2], [a]) != disk_cache.cache_key("f", [1], [a])


# --------------------------------------------------------------------------- the Jury terms (analysis.stability)
def _jury_direct(d, values):
    """Each Jury condition's (X, Y) evaluated by sympy substitution (exact rationals, then float)."""
    import sympy as sp
    from stabkit.analysis.stability import jury_conditions

    syms, conds, _ = jury_conditions(d)
    sub = dict(zip(syms, (sp.Rational(v) for v in values)))
    return [(float(X.subs(sub)), None if Y is None else float(Y.subs(sub))) for X, Y in conds]


@pytest.mark.parametrize("d", [0, 1])
def test_cached_jury_terms_are_the_sympy_conditions(tmp_path, monkeypatch, d):
    from stabkit.analysis import stability as S

    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path))
    S._jury_numeric.cache_clear()
    S._jury_numeric(d)  # derives and writes
    S._jury_numeric.cache_clear()
    monkeypatch.setattr(S, "_jury_terms", lambda d: pytest.fail("derived again despite a valid cache entry"))
    _, pairs = S._jury_numeric(d)  # read back
    S._jury_numeric.cache_clear()
    rng = np.random.default_rng(d)
    for _ in range(20):
        v = [float(x) for x in rng.uniform(-2, 2, size=6)]
        for (X, Y), (x, y) in zip(pairs, _jury_direct(d, v)):
            assert X(*v) == pytest.approx(x, rel=1e-12, abs=1e-12)
            assert (Y is None) == (y is None) and (Y is None or Y(*v) == pytest.approx(y, rel=1e-12, abs=1e-12))


@pytest.mark.parametrize("content", ["{not json", json.dumps({"key": "other", "value": {}})])
def test_corrupt_jury_cache_is_rederived(tmp_path, monkeypatch, content):
    from stabkit.analysis import stability as S

    monkeypatch.setenv("STABKIT_CACHE_DIR", str(tmp_path))
    S._jury_numeric.cache_clear()
    S._jury_numeric(1)
    (path,) = tmp_path.glob("jury-*.json")
    good = json.loads(path.read_text())
    for bad in (content, json.dumps({"key": good["key"], "value": {"factors": [[["x", 1]]], "pairs": []}}),
                json.dumps({"key": good["key"], "value": {"factors": [], "pairs": []}}),  # well-formed, truncated
                json.dumps({"key": good["key"], "value": {**good["value"], "pairs": good["value"]["pairs"][:-1]}})):
        path.write_text(bad)
        S._jury_numeric.cache_clear()
        lims = S.closed_form_interval(1e-4, 2.5e-3, 2e-4, B=1e-3, delay=1)
        assert lims[0][1] == pytest.approx(S.stability_boundary(1e-4, 2.5e-3, 2e-4, B=1e-3, delay=1).K_max, rel=1e-6)
        assert json.loads(path.read_text()) == good  # rewritten
    S._jury_numeric.cache_clear()


def test_warm_closed_form_does_not_import_sympy(tmp_path):
    code = ("import sys; from stabkit.analysis.stability import closed_form_interval as c; "
            "print(c(1e-4, 2.5e-3, 2e-4, B=1e-3, delay=1)[0][1]); print('sympy' in sys.modules)")
    env = dict(os.environ, PYTHONPATH=str(ROOT), STABKIT_CACHE_DIR=str(tmp_path))
    cold, warm = (subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                                 check=True).stdout.split() for _ in range(2))
    assert cold[1] == "True" and warm == [cold[0], "False"]


# --------------------------------------------------------------------------- the kernel warm-up child
def test_warmup_sees_an_empty_numba_cache_and_can_be_turned_off(tmp_path):
    code = ("import os; from stabkit.validation import warmup; print(warmup._general_cached()); "
            "os.environ['STABKIT_NO_WARMUP'] = '1'; print(warmup.start())")
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path))
    env.pop("STABKIT_NO_WARMUP", None)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["False", "None"]
    assert list(tmp_path.rglob("*.nb[ic]")) == []  # looking did not compile anything


def test_warmup_waits_for_an_idle_cpu(monkeypatch):
    from stabkit.validation import warmup

    monkeypatch.setattr(warmup, "_general_cached", lambda: False)
    monkeypatch.setattr(warmup, "_free_cpus", lambda: 1.2)  # another process takes most of the second CPU
    assert warmup.start() is None
    monkeypatch.setattr(warmup, "_free_cpus", lambda: 2.0)
    monkeypatch.setattr(warmup, "_CHILD", "pass")
    child = warmup.start()
    assert child is not None
    warmup.finish(child)
    assert child.returncode == 0
    # where the idle time cannot be read: the load average
    monkeypatch.setattr(warmup, "_free_cpus", lambda: None)
    monkeypatch.setattr(warmup.os, "getloadavg", lambda: (64.0, 64.0, 64.0))
    assert warmup.start() is None
    monkeypatch.setattr(warmup.os, "getloadavg", lambda: (0.0, 0.0, 0.0))
    monkeypatch.setattr(warmup.os, "cpu_count", lambda: 4)
    child = warmup.start()
    assert child is not None
    warmup.finish(child)


@pytest.mark.skipif(not os.path.exists("/proc/stat"), reason="the idle time is read from /proc/stat")
def test_free_cpus_sees_busy_cpus_and_counts_this_process_tree():
    """Busy children not yet reaped count as other processes; a reaped child's CPU time counts as ours."""
    from stabkit.validation import warmup

    spin = "import time\nt = time.process_time()\nwhile time.process_time() - t < 1.5: pass"
    warmup._free_cpus()
    busy = [subprocess.Popen([sys.executable, "-c", spin]) for _ in range(2 * (os.cpu_count() or 1))]
    time.sleep(1.0)
    free = warmup._free_cpus()  # this process slept; every CPU ran a spinning child
    for p in busy:
        p.wait()
    assert free is not None and free < 1.0 + warmup.SPARE_MIN
    warmup._free_cpus()
    before = os.times()
    t0 = time.monotonic()
    subprocess.run([sys.executable, "-c", spin.replace("1.5", "0.5")], check=True)
    after = os.times()
    time.sleep(max(0.0, warmup.WINDOW_MIN - (time.monotonic() - t0)))
    used = after.children_user + after.children_system - before.children_user - before.children_system
    dt = time.monotonic() - t0
    assert warmup._free_cpus() >= used / dt - 0.05  # at least our own child's share, whatever the load


def test_warmup_finish_stops_a_child_that_takes_too_long(monkeypatch):
    from stabkit.validation import warmup

    warmup.finish(None)
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    monkeypatch.setattr(warmup, "WAIT", 0.2)
    warmup.finish(child)
    assert child.returncode is not None and child.returncode != 0


def test_warmup_child_failing_leaves_the_report_to_compile(monkeypatch):
    from stabkit.validation import warmup

    monkeypatch.setattr(warmup, "_general_cached", lambda: False)
    monkeypatch.setattr(warmup, "spare_cpu", lambda: True)
    monkeypatch.setattr(warmup, "_CHILD", "raise SystemExit(3)")
    child = warmup.start()
    assert child is not None
    warmup.finish(child)
    assert child.returncode == 3  # finish returned; the validation then compiles in this process


def test_finish_compiles_the_wall_kernel_while_the_child_runs(monkeypatch):
    from stabkit.validation import warmup

    seen = []
    monkeypatch.setattr(warmup, "_compile_wall", lambda: seen.append("wall"))
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(3)"])
    warmup.finish(child)
    assert seen == ["wall"] and child.returncode == 0
    warmup.finish(child)  # the second call (run_study's finally) has nothing left to do
    assert seen == ["wall"]
    done = subprocess.Popen([sys.executable, "-c", "pass"])
    done.wait()
    warmup.finish(done)
    assert seen == ["wall"]


def test_compile_wall_fills_the_specialisation_the_validation_runs(tmp_path):
    """In an empty numba cache: _compile_wall writes the recording wall kernel; a validation wall run
    (python-control's forced-response check of the bench) then runs on it and adds no other specialisation."""
    code = ("import glob, sys; from stabkit.validation import warmup; warmup._compile_wall(); "
            "n = lambda k: len(glob.glob(sys.argv[1] + f'/**/{k}._kernel_serial-*.nbc', recursive=True)); "
            "print(n('kernel_wall')); from stabkit.spec import load_default; "
            "from stabkit.validation.study import damped_device; "
            "from stabkit.validation.linear_checks import forced_response_verdict; s = load_default(); "
            "v = forced_response_verdict(damped_device(s), 20.0, motor=s.motor); "
            "print(n('kernel_wall'), n('kernel_numba'), v.agree)")
    env = dict(os.environ, PYTHONPATH=str(ROOT), NUMBA_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path)], capture_output=True, text=True, env=env,
                         check=True)
    # one wall specialisation before and after; the run was on it (the general kernel never compiled)
    assert out.stdout.split() == ["1", "1", "0", "True"]
