"""Numerics of coupling-explorer: generated model functions, analyses, CLI and app."""

from .model import MODEL_NAMES as MODEL_NAMES
from .model import ModelError as ModelError
from .model import NumericModel as NumericModel
from .model import load_model as load_model

__all__ = ["MODEL_NAMES", "ModelError", "NumericModel", "load_model"]
