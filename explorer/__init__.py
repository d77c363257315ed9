"""Numerics of coupling-explorer: generated model functions, analyses, CLI and app."""

from ._numba_cache import configure_numba_cache

configure_numba_cache()

from .model import MODEL_NAMES as MODEL_NAMES  # noqa: E402
from .model import ModelError as ModelError  # noqa: E402
from .model import NumericModel as NumericModel  # noqa: E402
from .model import load_model as load_model  # noqa: E402

__all__ = ["MODEL_NAMES", "ModelError", "NumericModel", "load_model"]
