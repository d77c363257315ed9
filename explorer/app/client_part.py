"""What the parts of a :class:`.ui.ClientUI` that are mixed into it (:class:`.view_state.ViewState`,
:class:`.jobs_tab.JobsTab`) read of the client's UI: the client, its session, the model choice and whether the
client has gone."""

from __future__ import annotations

from typing import Any

__all__ = ["ClientPart"]


class ClientPart:
    """The attributes a part of :class:`.ui.ClientUI` reads (set by the client's UI)."""

    client: Any  # the viser client
    session: Any  # the client's :class:`.session.Session`
    models: Any  # the model choice (:class:`.model_mode.ModelMode`)

    def _gone(self) -> bool:
        """Whether the client has left (the class this is mixed into says)."""
        raise NotImplementedError
