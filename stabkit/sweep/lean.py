"""The released-wall sweep's run without the energy ledger (what :func:`measure_released` does not read).

:func:`stabkit.sweep.scenario.measure_released` reads, of a chunk's
:class:`~stabkit.simulation.SimResult`, only ``params``, ``T``,
``batch_shape``, ``wall_measures``, ``tail_ptp`` and ``stable``; ``stable``
(:func:`stabkit.simulation.result.verdicts`) needs the kernel's ``alive``,
divergence code, the tail's range of theta, the farthest excursion before it,
the final ``W_motor`` and ``KE`` and ``W_motor`` at the tail's start (the
runaway test). The observer E, the Van Loan ``int omega^2`` form (``D_viscous``,
``D_brake``), the ledger residual, the minimum motor energy and the
penetration are never read: :func:`summaries_run` runs the dedicated wall
kernel's form that skips them (:func:`stabkit.simulation.kernel_wall._kernel_sweep`,
and for the common shape its blocked form, members in lockstep,
:mod:`stabkit.simulation.kernel_sweep_block`; everything they do compute is
the same to the bit, tests/test_sweep_lean.py and tests/test_sweep_block.py).
"""
from __future__ import annotations

import inspect
from typing import Any, Mapping

from ..simulation import simulate
from .scenario import measure_released

__all__ = ["LEAN", "lean_applies", "summaries_run"]

#: use the ledger-free kernel for the runs it applies to (tests switch it off to compare with simulate())
LEAN = True

#: simulate()'s keyword options and their defaults (the setup is built with the same values simulate uses)
_DEFAULTS = {k: p.default for k, p in inspect.signature(simulate).parameters.items() if p.kind == p.KEYWORD_ONLY}


def lean_applies(setup: Any, opts: Mapping[str, Any]) -> bool:
    """Whether a chunk of ``setup`` run with ``opts`` may skip the ledger.

    Only for :func:`measure_released` (another ``measure`` may read anything of
    the result) with the in-kernel measurements and neither series nor events.
    """
    return (LEAN and setup.measure is measure_released and bool(opts.get("wall_measures"))
            and not opts.get("keep_series", _DEFAULTS["keep_series"])
            and not opts.get("events", _DEFAULTS["events"]) and opts.get("engine", "auto") != "numpy")


def summaries_run(args: tuple, batch: Mapping[str, Any], opts: Mapping[str, Any]):
    """``simulate(*args, batch=batch, **opts)`` on the ledger-free wall kernel (:func:`lean_applies` holds).

    Returns
    -------
    SimResult
        As simulate's, with the fields of :func:`stabkit.simulation.engine_numba.run`
        ``ledger=False`` NaN and passivity not judged.

    Raises
    ------
    InputError
        As simulate; ``field="wall_measures"`` when the run does not have the
        dedicated kernel's shape (the caller then measures recorded series).
    """
    from ..simulation import engine_numba
    from ..simulation.setup import build_setup

    unknown = set(opts) - set(_DEFAULTS)
    if unknown:  # as simulate() itself would refuse them
        raise TypeError(f"simulate() got unexpected keyword arguments {sorted(unknown)}")
    # (wall_measures=True: build_setup refuses any engine but numba, engine_numba.run any kernel but the wall's)
    return engine_numba.run(build_setup(*args, **{**_DEFAULTS, **opts, "batch": batch}), ledger=False)
