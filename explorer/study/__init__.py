"""Grid studies of gait optimisations: the grid, the resumable result store, local or Dask runs.

- :mod:`explorer.study.grid`: the speed x step-length grid of docs/methods.md#gait-optimisation (exact arithmetic);
- :mod:`explorer.study.store`: the SQLite result store (one transaction per gait, resumable);
- :mod:`explorer.study.backends`: in-process, local process pool or Dask distributed execution;
- :mod:`explorer.study.screen`: the speed-level screen (one relaxed problem per speed, D free);
- :mod:`explorer.study.interval`: the interval rule (no solves past a speed's band of gaits);
- :mod:`explorer.study.run`: tasks with warm starts from solved neighbours, and :func:`run_grid`.
"""

from .backends import BackendError as BackendError
from .backends import make_backend as make_backend
from .grid import DEFAULT_GRID_SIZE as DEFAULT_GRID_SIZE
from .grid import GridError as GridError
from .grid import GridPoint as GridPoint
from .grid import GridSpec as GridSpec
from .run import GridReport as GridReport
from .run import GridTask as GridTask
from .run import StudyError as StudyError
from .run import default_solve as default_solve
from .run import run_grid as run_grid
from .run import study_key as study_key
from .screen import SCREEN_STATUS as SCREEN_STATUS
from .screen import ScreenTask as ScreenTask
from .screen import SpeedVerdict as SpeedVerdict
from .store import GridRecord as GridRecord
from .store import ResultStore as ResultStore
from .store import ScreenRecord as ScreenRecord
from .store import StoreError as StoreError
from .store import StudyKey as StudyKey

__all__ = ["BackendError", "DEFAULT_GRID_SIZE", "GridError", "GridPoint", "GridReport", "GridSpec", "GridTask",
           "GridRecord", "ResultStore", "SCREEN_STATUS", "ScreenRecord", "ScreenTask", "SpeedVerdict", "StoreError",
           "StudyError", "StudyKey", "default_solve", "make_backend", "run_grid", "study_key"]
