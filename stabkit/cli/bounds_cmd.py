"""``stabkit bounds``: the analytic limits of a device (the JSON contract is in the README).

``stabkit bounds [SPEC] [--J J] [--b b] [--T T] [--K K] [--B B] [--delay D]
[--coulomb FC] [--counts-per-rev N] [--json]`` and
``stabkit bounds --tf NUM DEN --T T --b b [--delay D] [--json]``.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys

from ..errors import InputError
from .common import (add_hardware_flags, add_spec_argument, dump_json, locate, located, number,
                     spec_with_overrides)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "bounds",
        help="analytic passivity / stability / quantization limits",
        description="Analytic limits of the device: the sampled spring's k_lim (2b/((2d+1)T) with d "
        "samples of delay), Colgate-Schenkel passivity, exact discrete-time stability, brake damping "
        "b + B > TK/2 (and the brake as the controller commands it), Abbott-Okamura quantization; then, "
        "per configuration (motor alone, with the brake's damping, with stiffness bounding), the largest "
        "passive and stable stiffness and the limit that binds.",
    )
    add_spec_argument(p)
    add_hardware_flags(p)
    p.add_argument("--K", type=number, metavar="K",
                   help="VIRTUAL stiffness of the rendered wall [N m/rad] (for b_min and brake_damping_min)")
    p.add_argument("--B", type=number, metavar="B",
                   help="VIRTUAL damping of the rendered wall K + B(1 - z^-1)/T [N m s/rad] (default 0; "
                   "the device's physical damping is --b)")
    p.add_argument(
        "--tf",
        nargs=2,
        metavar=("NUM", "DEN"),
        help="arbitrary environment H(z): comma-separated coefficients, descending powers of z",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.set_defaults(handler=run)


def _coefficients(flag: str, text: str) -> list[float]:
    parts = [t.strip() for t in text.split(",")]
    if not parts or any(t == "" for t in parts):
        raise InputError(flag, f"expected comma-separated numbers, got {text!r}")
    out = []
    for t in parts:
        try:
            out.append(float(t))
        except ValueError:
            raise InputError(flag, f"expected comma-separated numbers, got {t!r} in {text!r}") from None
    return out


def run(args: argparse.Namespace) -> int:
    from ..analysis.bounds import spec_bounds, tf_bounds  # lazy: keep `stabkit --help` fast
    from ..analysis.limits import as_json
    from ..models.units import units_of

    spec = spec_with_overrides(args)
    if args.tf is not None:
        for flag in ("K", "B"):
            if getattr(args, flag) is not None:
                raise InputError("--tf", f"conflicts with --{flag}: H(z) already defines the environment")
        from ..analysis.transfer import as_tf, split_gain

        num = _coefficients("--tf NUM", args.tf[0])
        den = _coefficients("--tf DEN", args.tf[1])
        try:
            split_gain(*as_tf((num, den), field="--tf"), field="--tf")  # refuse here, named as the user wrote it
            # the loop the simulator integrates: the brake's always-on drag adds to b, the motor's current loop lags
            drag = spec.brake.viscous if spec.brake is not None else 0.0
            device = dataclasses.replace(spec.device, b=spec.device.b + drag) if drag else spec.device
            result = tf_bounds((num, den), device, current_lag=spec.motor.current_lag if spec.motor else 0.0)
        except InputError as exc:  # H(z) came from --tf, the device from the spec or the flags
            flag = {"--tf numerator": "--tf NUM", "--tf denominator": "--tf DEN"}.get(exc.field, exc.field)
            raise (InputError(flag, exc.message) if flag.startswith("--") else locate(exc, spec, args=args)) from None
    else:
        with located(spec, args=args):
            result = spec_bounds(spec, K=args.K, B=args.B if args.B is not None else 0.0)
    if args.json:
        out = result.as_dict()
        if args.tf is None:  # keyed by the attribute names of DeviceBounds and ConfigurationLimits
            out["configurations"] = [as_json(c) for c in result.configurations]
        sys.stdout.write(dump_json(out, units=units_of(spec)) + "\n")
    else:
        sys.stdout.write(result.as_text(units_of(spec)) + "\n")
    return 0
