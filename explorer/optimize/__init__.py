"""Gait optimisation by direct collocation, CasADi + IPOPT (docs/methods.md#gait-optimisation): the two-link
biped, and the n-DOF models (the last four modules below).

- :mod:`.collocation`: the scheme (30 elements, degree-3 Lagrange polynomials, Radau IIA points);
- :mod:`.presets`: the limits of Table II and the named relaxations, and the check of a request;
- :mod:`.constraints`: the constraint table, serving the NLP and the NumPy re-check of a solution;
- :mod:`.objectives`: the objective registry;
- :mod:`.hzd`: the virtual constraint inside the NLP (HZD-consistent optimisation);
- :mod:`.nlp`: the NLP built from them, once per structure;
- :mod:`.guesses`: initial guesses and the swing-clearance weights;
- :mod:`.driver`: :func:`optimize_gait`, the guesses tried in turn and each solve re-checked;
- :mod:`.result`: :class:`OptimizeResult`, a gait and its figures or a failed solve;
- :mod:`.ndof_models`, :mod:`.ndof_constraints`, :mod:`.ndof_nlp`, :mod:`.ndof_driver`: the same scheme for the
  n-DOF models with one degree of underactuation (``three-link``, ``five-link``): per-model presets, their
  constraint table (the same :class:`.constraints.Constraint` rows), the NLP with ``m`` torques and
  :func:`.ndof_driver.optimize_model_gait`, which returns an :class:`explorer.model_gait.ModelGait`.

The objective registry and the presets are imported with the package; the rest (CasADi, the NLP) on first
use of one of its names, so that a command line can list the objectives without loading CasADi.
"""

from importlib import import_module
from typing import TYPE_CHECKING, Any

from .objectives import OBJECTIVE_REGISTRY as OBJECTIVE_REGISTRY
from .objectives import OBJECTIVES as OBJECTIVES
from .objectives import Objective as Objective
from .presets import LIMITS as LIMITS
from .presets import MARGINS as MARGINS
from .presets import InfeasibleRequest as InfeasibleRequest
from .presets import check_request as check_request

if TYPE_CHECKING:
    from .collocation import C_MAT as C_MAT
    from .collocation import DEGREE as DEGREE
    from .collocation import ELEMENTS as ELEMENTS
    from .collocation import QUAD as QUAD
    from .collocation import dense_solution as dense_solution
    from .constraints import TABLE as CONSTRAINT_TABLE
    from .driver import CheckedSolve as CheckedSolve
    from .driver import Progress as Progress
    from .driver import optimize_gait as optimize_gait
    from .driver import solve_checked as solve_checked
    from .guesses import initial_clearance_weights as initial_clearance_weights
    from .guesses import swing_guesses as swing_guesses
    from .nlp import Transcription as Transcription
    from .nlp import transcription as transcription
    from .result import OptimizeResult as OptimizeResult

_LAZY = {"C_MAT": "collocation", "DEGREE": "collocation", "ELEMENTS": "collocation", "QUAD": "collocation",
         "dense_solution": "collocation", "CONSTRAINT_TABLE": "constraints", "CheckedSolve": "driver",
         "Progress": "driver", "optimize_gait": "driver", "solve_checked": "driver",
         "initial_clearance_weights": "guesses", "swing_guesses": "guesses", "OptimizeResult": "result",
         "Transcription": "nlp", "transcription": "nlp"}

__all__ = ["OBJECTIVES", "OBJECTIVE_REGISTRY", "Objective", "LIMITS", "MARGINS", "InfeasibleRequest",
           "check_request", "C_MAT", "DEGREE", "ELEMENTS", "QUAD", "dense_solution", "CONSTRAINT_TABLE",
           "CheckedSolve", "Progress", "optimize_gait", "solve_checked", "initial_clearance_weights", "swing_guesses",
           "OptimizeResult", "Transcription", "transcription"]


def __getattr__(name: str) -> Any:
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    module = import_module(f".{_LAZY[name]}", __name__)
    value = getattr(module, "TABLE" if name == "CONSTRAINT_TABLE" else name)
    globals()[name] = value
    return value
