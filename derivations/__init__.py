"""Symbolic derivations (SymPy only): planar models, their dynamics, velocity decomposition,
coupling coefficients, impact map, LaTeX walkthroughs and code export.

``derive(model)`` runs the whole pipeline (cached on disk); ``get_model(name)`` returns a shipped
model; :mod:`derivations.codegen` prints the result as NumPy, C, CasADi or Octave code and
:mod:`derivations.walkthrough` as a classroom walkthrough.
"""

from .derive import Derivation as Derivation
from .derive import derive as derive
from .derive import derive_uncached as derive_uncached
from .model import Contact as Contact
from .model import Coordinate as Coordinate
from .model import Parameter as Parameter
from .model import PlanarModel as PlanarModel
from .model import PointMass as PointMass
from .model import RigidBody as RigidBody
from .models import MODELS as MODELS
from .models import get_model as get_model

__all__ = ["Contact", "Coordinate", "Derivation", "MODELS", "Parameter", "PlanarModel", "PointMass",
           "RigidBody", "derive", "derive_uncached", "get_model"]
