"""stabkit: stability of sampled-data haptic interfaces with a brake and a motor.

See docs/architecture.md for the data flow: spec -> models -> analysis ->
simulation -> validation -> report -> cli.
"""
from .errors import InputError, SimulationError, SpecError, StabkitError

__version__ = "0.1.0"

__all__ = ["StabkitError", "SpecError", "InputError", "SimulationError", "__version__"]
