"""The delay check of the analyses (defined in :mod:`stabkit.models._delay`)."""
from ..models._delay import delay_samples

__all__ = ["delay_samples"]
