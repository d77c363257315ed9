"""A tab's view as settings: the handles of its settings by a stable key, kept by the browser (its
``localStorage``: a reload keeps them), written into the link to this view (:mod:`.link`) and applied back
from either. A mixin of :class:`.ui.ClientUI`, whose handles it reads."""

from __future__ import annotations

import json
import math
import threading
from typing import Any

from .client_part import ClientPart
from .link import TEXT_KEYS, share_url

__all__ = ["ViewState", "STORAGE_KEY"]

STORAGE_KEY = "settings"  # the browser's localStorage entry of this app's settings


class ViewState(ClientPart):
    """The settings of a :class:`.ui.ClientUI` (see the module docstring)."""

    gait: Any
    compare: Any
    params: dict[str, Any]
    Kp: Any
    Kd: Any
    sigma: Any
    seed: Any
    mismatch: Any
    steps: Any
    speed: Any
    arrows: Any
    share: Any
    tour: Any
    _host: str

    def _handles(self) -> dict[str, Any]:
        """The settings' handles by a stable key (gait and comparison first: they reset the walk; the model and
        its settings last: the model's gait list and parameter sliders are those of the model chosen)."""
        return {"gait": self.gait, "compare": self.compare, **{f"param.{n}": h for n, h in self.params.items()},
                "Kp": self.Kp, "Kd": self.Kd, "sigma": self.sigma, "seed": self.seed, "mismatch": self.mismatch,
                "steps": self.steps, "speed": self.speed, "arrows": self.arrows, **self.models.handles()}

    def _values(self) -> dict[str, Any]:
        return {key: handle.value for key, handle in self._handles().items()}

    def _apply(self, values: dict[str, Any]) -> None:
        """Set the handles to ``values`` (unknown keys and gaits ignored; numbers clamped by their handles). The
        handles are looked up again for each key: choosing a model changes its gait list and sliders."""
        for key, value in values.items():
            handle = self._handles().get(key)
            if handle is None:
                continue
            if key in TEXT_KEYS:
                if isinstance(value, str) and value in handle.options and handle.value != value:
                    handle.value = value
            elif isinstance(value, bool):
                if isinstance(handle.value, bool):
                    handle.value = value
            elif isinstance(value, int | float) and math.isfinite(value):
                handle.value = value
        self.session.clock.t = 0.0

    def _open_link(self, values: dict[str, Any]) -> None:
        """The settings of a link to a view (see :mod:`.link`): its tour step first, then its settings."""
        if self._gone():
            return
        step = values.pop("tour", None)
        if isinstance(step, float) and step >= 1:
            self.tour.go(int(step) - 1)
        self._apply(values)

    def _share(self) -> None:
        """The link to this view, in the Walk tab's box."""
        step = {"tour": self.tour.index + 1} if self.tour.index else {}  # a tour past its first step
        url = share_url(self._host, {**self._values(), **step})
        if self.share.value != url:
            self.share.value = url

    def _store(self) -> None:
        self._share()
        try:
            self.client.local_storage.set_item(STORAGE_KEY, json.dumps(self._values()))
        except Exception:  # no storage (another viser, a closed tab): settings are simply not kept
            pass

    def _restore(self) -> None:
        """The settings this browser kept from its last visit (viser's localStorage), applied once."""
        try:
            text = self.client.local_storage.get_item(STORAGE_KEY, timeout=5.0)
        except Exception:  # no answer, or storage blocked: start from the defaults
            return
        if not text or self._gone():
            return
        try:
            values = json.loads(text)
        except ValueError:
            return
        if isinstance(values, dict) and values != self._values():
            self._apply(values)

    def _start_restore(self, linked: dict[str, Any]) -> None:
        """In a thread: a link to a view wins over what this browser kept."""
        threading.Thread(target=self._open_link if linked else self._restore, args=(linked,) if linked else (),
                         name=f"restore-{self.client.client_id}", daemon=True).start()
