"""Transfer-function helpers, re-exported from :mod:`stabkit.models.transfer`.

They live with the models because ``LTIEnvironment`` normalises its H(z)
with :func:`as_tf`, and models may not import analyses (see
``docs/architecture.md``, "Import order"). This module keeps the old import
path ``stabkit.analysis.transfer`` working.
"""
from ..models.transfer import TFLike, as_tf, delayed, eval_tf, split_gain, unit_circle_response, wall_tf

__all__ = ["as_tf", "split_gain", "eval_tf", "unit_circle_response", "delayed", "wall_tf", "TFLike"]
