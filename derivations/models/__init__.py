"""The shipped models, by name."""

from __future__ import annotations

from collections.abc import Callable

from ..model import PlanarModel
from .acrobot import acrobot
from .five_link import five_link, five_link_passive_knees
from .three_link import three_link
from .two_link import two_link

__all__ = ["MODELS", "get_model", "two_link", "acrobot", "three_link", "five_link",
           "five_link_passive_knees"]

MODELS: dict[str, Callable[[], PlanarModel]] = {
    "two-link": two_link,
    "acrobot": acrobot,
    "three-link": three_link,
    "five-link": five_link,
    "five-link-passive-knees": five_link_passive_knees,
}


def get_model(name: str) -> PlanarModel:
    """The shipped model called ``name``; ``KeyError`` with the known names otherwise."""
    try:
        return MODELS[name]()
    except KeyError:
        raise KeyError(f"unknown model {name!r}; shipped models: {', '.join(MODELS)}") from None
