"""Measurements of simulation results, re-exported from :mod:`stabkit.simulation.measure`.

They live next to the simulator they read; this module keeps the old import
path working.
"""
from ..simulation.measure import (StiffnessFit, contact_oscillation, contact_phase, first_after, first_event_times,
                                  growth_rate, highpass_ptp, oscillation_ptp, wall_stiffness)

__all__ = ["growth_rate", "first_event_times", "first_after", "StiffnessFit", "wall_stiffness", "oscillation_ptp",
           "highpass_ptp", "contact_phase", "contact_oscillation"]
