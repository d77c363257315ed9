"""Gait optimisation of the two-link biped by direct collocation (docs/methods.md#gait-optimisation), CasADi + IPOPT.

- :mod:`.collocation`: the scheme (30 elements, degree-3 Lagrange polynomials, Radau IIA points);
- :mod:`.presets`: the limits of Table II and the named relaxations, and the check of a request;
- :mod:`.constraints`: the constraint table, serving the NLP and the NumPy re-check of a solution;
- :mod:`.objectives`: the objective registry;
- :mod:`.hzd`: the virtual constraint inside the NLP (HZD-consistent optimisation);
- :mod:`.transcription`: the NLP built from them, once per structure;
- :mod:`.guesses`: initial guesses and the swing-clearance weights;
- :mod:`.driver`: :func:`optimize_gait`, the guesses tried in turn and each solve re-checked;
- :mod:`.result`: :class:`OptimizeResult`, a gait and its figures or a failed solve.
"""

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
from .objectives import OBJECTIVE_REGISTRY as OBJECTIVE_REGISTRY
from .objectives import OBJECTIVES as OBJECTIVES
from .objectives import Objective as Objective
from .presets import LIMITS as LIMITS
from .presets import MARGINS as MARGINS
from .presets import InfeasibleRequest as InfeasibleRequest
from .presets import check_request as check_request
from .result import OptimizeResult as OptimizeResult
from .transcription import Transcription as Transcription
from .transcription import transcription as transcription

__all__ = ["OBJECTIVES", "OBJECTIVE_REGISTRY", "Objective", "LIMITS", "MARGINS", "OptimizeResult", "InfeasibleRequest",
           "optimize_gait", "check_request", "Transcription", "transcription", "ELEMENTS", "DEGREE", "C_MAT", "QUAD",
           "Progress", "CheckedSolve", "solve_checked", "dense_solution", "swing_guesses",
           "initial_clearance_weights", "CONSTRAINT_TABLE"]
