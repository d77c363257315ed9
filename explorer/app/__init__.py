"""The explorer in the browser (viser): watch the biped walk, slide its parameters, see the coupling
live, optimise gaits and estimate the region of attraction from the page.

``coupling-explorer`` (or ``coupling-explorer serve``) runs :func:`serve`; each tab gets a
:class:`Session` (:mod:`.session`) and its controls (:mod:`.ui`).
"""

from .server import DEFAULT_HOST as DEFAULT_HOST
from .server import DEFAULT_PORT as DEFAULT_PORT
from .server import ExplorerServer as ExplorerServer
from .server import serve as serve
from .session import Session as Session
from .views import Settings as Settings
from .views import ShownWalk as ShownWalk
from .views import closed_loop as closed_loop

__all__ = ["DEFAULT_HOST", "DEFAULT_PORT", "ExplorerServer", "Session", "Settings", "ShownWalk", "closed_loop", "serve"]
