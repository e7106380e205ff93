"""Analytic limits (pure functions returning frozen result objects).

The main entry points, by question:

* is this environment passive on my device? :func:`colgate_schenkel`,
  :func:`passive_K_max`, :func:`wall_b_min` (Colgate & Schenkel 1997; paper eq. 1);
  with a current-loop lag or a fractional delay (keywords ``current_lag``,
  ``fractional_delay``) the exact density :func:`passivity_density`;
* how much brake damping does a stiffness need? :func:`brake_damping` (paper sec. 2; the
  brake as the controller commands it: :func:`commanded_brake_bound`);
* where does the sampled loop go unstable? :func:`stability_boundary`;
* what do quantization and friction allow? :func:`quantization_bound` (Abbott & Okamura 2005);
  the exact quantizer limit cycles of the sampled wall: :func:`periodic_orbit`, :func:`release_orbit`,
  :func:`symmetric_orbits` on :func:`sampled_wall`;
* Nyquist regions (paper Fig. 3): :func:`nyquist_regions`;
* limit cycles: :func:`describing_function`, :func:`predict_limit_cycles`;
* Z-width (paper Fig. 1): :func:`stabkit.analysis.zwidth.zwidth` (the function shares its
  module's name, so import it from there; its result :class:`ZWidthResult` is exported here);
  everything at once: :func:`device_bounds` (:func:`spec_bounds` adds, per configuration,
  which limit binds: :func:`configuration_limits`, :func:`binding_limit`).

Every name of ``__all__`` is loaded on first use (PEP 562), so that
``import stabkit.analysis`` stays cheap; ``dir()`` lists them.
"""
# name -> submodule; imported on first use (PEP 562) so that importing one
# submodule (e.g. transfer) does not pull in sympy and scipy. __all__ and
# __dir__ are generated from this table: one list to keep.
_WHERE = {
    # entry points
    'device_bounds': 'bounds',
    'tf_bounds': 'bounds',
    'spec_bounds': 'bounds',
    'binding_limit': 'limits',
    'configuration_limits': 'limits',
    'brake_damping': 'brake_damping',
    'brake_damping_min': 'brake_damping',
    'motor_K_max_with_brake': 'brake_damping',
    'commanded_brake_bound': 'brake_commanded',
    'coulomb_saturation_cycles': 'coulomb_saturation',
    'describing_function': 'describing',
    'coulomb_saturation_balance': 'harmonic_balance',
    'saturation_balance': 'harmonic_balance',
    'predict_limit_cycles': 'limit_cycles',
    'colgate_schenkel': 'passivity',
    'k_lim': 'passivity',
    'passive_B_range': 'passivity',
    'passive_K_max': 'passivity',
    'passive_K_range': 'passivity',
    'wall_b_min': 'passivity',
    'wall_polynomials': 'passivity',
    'lag_b_function': 'passivity_lag',
    'passivity_density': 'passivity_lag',
    'torque_path_terms': 'passivity_lag',
    'velocity_tf': 'passivity_lag',
    'quantization_bound': 'quantization',
    'sampled_wall': 'quantizer_orbits',
    'periodic_orbit': 'quantizer_orbits',
    'release_orbit': 'quantizer_orbits',
    'symmetric_orbits': 'quantizer_orbits',
    'min_contact_stiffness': 'regions',
    'nyquist_regions': 'regions',
    'is_stable': 'stability',
    'stability_boundary': 'stability',
    'plant_stability_boundary': 'stability',
    'stability_region': 'stability',
    # the results they return
    'Result': '_result',
    'DeviceBounds': 'bounds',
    'TFBounds': 'bounds',
    'Binding': 'limits',
    'Candidate': 'limits',
    'ConfigurationLimits': 'limits',
    'BrakeDampingResult': 'brake_damping',
    'CommandedBrakeBound': 'brake_commanded',
    'CombinedCycle': 'coulomb_saturation',
    'HarmonicCycle': 'harmonic_balance',
    'LimitCycle': 'limit_cycles',
    'LimitCycleResult': 'limit_cycles',
    'PassivityResult': 'passivity',
    'QuantizationResult': 'quantization',
    'QuantizerOrbit': 'quantizer_orbits',
    'SampledWall': 'quantizer_orbits',
    'RegionsResult': 'regions',
    'ContactStiffness': 'regions',
    'StabilityResult': 'stability',
    'StabilityRegion': 'stability',
    'ZWidthResult': 'zwidth',
}

__all__ = sorted(_WHERE)

# brake_damping shares its submodule's name, and importing a submodule sets
# the package attribute to the module: bind the function now, so that
# ``stabkit.analysis.brake_damping`` is the function whatever was imported
# before (the submodule is light: no scipy, no sympy).
from .brake_damping import brake_damping  # noqa: E402


def __getattr__(name: str):
    if name in _WHERE:
        import importlib

        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_WHERE))
