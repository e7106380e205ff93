"""Analytic limits (pure functions returning frozen result objects).

The main entry points, by question:

* is this environment passive on my device? :func:`colgate_schenkel`,
  :func:`passive_K_max`, :func:`wall_b_min` (Colgate & Schenkel 1997; paper eq. 1);
* how much brake damping does a stiffness need? :func:`brake_damping` (paper sec. 2);
* where does the sampled loop go unstable? :func:`stability_boundary`;
* what do quantization and friction allow? :func:`quantization_bound` (Abbott & Okamura 2005);
* Nyquist regions (paper Fig. 3): :func:`nyquist_regions`;
* limit cycles: :func:`describing_function`, :func:`predict_limit_cycles`;
* Z-width (paper Fig. 1): :func:`stabkit.analysis.zwidth.zwidth` (the function shares its
  module's name, so import it from there); everything at once: :func:`device_bounds`.
"""
# name -> submodule; imported on first use (PEP 562) so that importing one
# submodule (e.g. transfer) does not pull in sympy and scipy.
_WHERE = {
    'device_bounds': 'bounds',
    'tf_bounds': 'bounds',
    'brake_damping': 'brake_damping',
    'brake_damping_min': 'brake_damping',
    'motor_K_max_with_brake': 'brake_damping',
    'describing_function': 'describing',
    'predict_limit_cycles': 'limit_cycles',
    'colgate_schenkel': 'passivity',
    'k_lim': 'passivity',
    'passive_B_range': 'passivity',
    'passive_K_max': 'passivity',
    'passive_K_range': 'passivity',
    'wall_b_min': 'passivity',
    'wall_polynomials': 'passivity',
    'quantization_bound': 'quantization',
    'min_contact_stiffness': 'regions',
    'nyquist_regions': 'regions',
    'is_stable': 'stability',
    'stability_boundary': 'stability',
    'stability_region': 'stability',
}



def __getattr__(name: str):
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "device_bounds", "tf_bounds", "brake_damping", "brake_damping_min", "motor_K_max_with_brake",
    "describing_function", "predict_limit_cycles", "colgate_schenkel", "k_lim", "passive_B_range",
    "passive_K_max", "passive_K_range", "wall_b_min", "wall_polynomials", "quantization_bound", "min_contact_stiffness",
    "nyquist_regions", "is_stable", "stability_boundary", "stability_region",
]
