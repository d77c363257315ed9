"""Values typed into the page's sliders and number boxes: a value beyond a range is brought into it once the typing
has stopped, and the page says so (a part of :class:`.ui.ClientUI`, mixed in through :class:`.jobs_tab.JobsTab`).

The page sends every keystroke (through one throttled sender) and its number box clamps only when it loses the focus,
so the server sees the values on the way (the ``2`` of a typed ``2030``) and decides only once a value has stayed.
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Callable
from typing import Any

from .client_part import ClientPart

__all__ = ["TypedValues", "SETTLE_S", "BOUND_NOTE_S", "tidy_max", "clamp", "number_text"]

# A typed value beyond a box's range is brought into the range once it has stayed this long (see ClientUI._settled):
# the page sends every keystroke, and a value brought in at once was written into the box under the typing hand
# (typing 0.097 for a slider from 0.1 sent 0 first, the box turned to 0.1 and the next keys made 0.1097)
SETTLE_S = 1.0
# A typed value on a slider's bound is noted if still there after this (see _watch_bounds): longer than SETTLE_S, as
# the 1 of a typed 1.03 (the page sends nothing for "1." and "1.0") is on the top of a range to 1 until the 3 comes
BOUND_NOTE_S = 1.5


def tidy_max(value: float, step: float = 0.01) -> float:
    """A slider maximum rounded up to its step (``4.799677 -> 4.80``)."""
    return round(math.ceil(value / step - 1e-9) * step, 10)


def clamp(value: float, lo: float, hi: float) -> float:
    return min(max(value, lo), hi)


def number_text(value: float) -> str:
    """A number as the page's lines write it: whole numbers in full (a seed of 2147483647, not 2.14748e+09),
    others to six significant digits."""
    v = float(value)
    return str(int(v)) if math.isfinite(v) and v.is_integer() and abs(v) < 1e15 else f"{v:g}"


class TypedValues(ClientPart):
    """How a typed value reaches the session: :meth:`_numeric` and :meth:`_watch_bounds` wire a handle."""

    error: Any  # the page's error line (set by the client's UI)

    def message(self, text: str, *, error: bool = False) -> None:
        raise NotImplementedError

    def _settled(self, handle: Any, raw: float, bring_in: Callable[[], None]) -> None:
        """``bring_in()`` once the typing has stopped: if ``handle`` still holds the typed ``raw`` after
        :data:`SETTLE_S` (the page sends each keystroke: a value that left the range on the way, the ``2`` of a
        typed ``2030``, is followed by the next key)."""

        def check() -> None:
            with contextlib.suppress(TypeError, ValueError):
                if not self._gone() and float(handle.value) == raw:
                    bring_in()

        timer = threading.Timer(SETTLE_S, check)
        timer.daemon = True
        timer.start()

    def _out_of_range(self, handle: Any, raw: float, used: float) -> str:
        return (f"{handle.label}: {number_text(raw)} is outside {number_text(handle.min)} to "
                f"{number_text(handle.max)}; using {number_text(used)}")

    def _numeric(self, handle: Any, apply: Callable[[float], Any], current: Callable[[], float],
                 cast: Callable[[float], float] = float) -> None:
        """``handle`` (a slider or number box) calls ``apply(value)``: a value typed outside its range is
        clamped once the typing has stopped (:meth:`_settled`; the box then shows the clamped value and the
        page says so); a value the model refuses is reported and the box goes back to the value in use."""

        def changed(ev: Any) -> None:
            raw = float(ev.target.value)
            lo, hi = float(handle.min), float(handle.max)
            value = cast(clamp(raw, lo, hi)) if math.isfinite(raw) else cast(current())
            if value != raw:
                def bring_in() -> None:  # the line after the walk it starts (a new walk clears the line)
                    handle.value = value  # calls this again with the value in range: walked, or refused and reset
                    if current() == value:
                        self.message(self._out_of_range(handle, raw, value), error=True)
                        return
                    why = self.error.content.removeprefix("**Error:** ")
                    self.message(f"{handle.label}: {number_text(raw)} is outside {number_text(lo)} to "
                                 f"{number_text(hi)}, and {number_text(value)} is refused ({why}); keeping "
                                 f"{number_text(current())}", error=True)

                if ev.client is not None and not (math.isfinite(raw) and lo <= raw <= hi):
                    self._settled(handle, raw, bring_in)
                else:
                    bring_in()
                return
            if value == current():  # the value in use (a reset after a refusal): nothing to walk again
                return
            if apply(value) is None and self.session.view is not None and current() != value:
                handle.value = current()  # refused: back to the value in use

        handle.on_update(changed)

    def _watch_bounds(self, handle: Any, clamp_raw: bool = True,
                      then: Callable[[float], Any] | None = None) -> None:
        """A value from the page that lands on ``handle``'s bound after a jump (a typed value): the page says that
        it is the end of the range, since the page's own number box clamps what is typed beyond the range when it
        loses the focus (a typed 150 for Kd arrives as 100). A drag to the end (a step at a time) says nothing,
        nor do the keystrokes on the way (a typed "150" passes 1 and 15 first): the note waits
        :data:`BOUND_NOTE_S` and is given only if the value is still on that bound. With ``clamp_raw`` a typed
        value beyond the range is brought in once the typing has stopped (:meth:`_settled`), the page says so,
        and ``then(value)`` is called with the value brought in."""
        last = {"value": float(handle.value)}

        def changed(ev: Any) -> None:
            value, before = float(handle.value), last["value"]
            lo, hi, step = float(handle.min), float(handle.max), float(handle.step or 0.0) or 1e-9
            if clamp_raw and ev.client is not None and not lo <= value <= hi:  # the box let it through
                used = clamp(value, lo, hi) if math.isfinite(value) else before

                def bring_in() -> None:
                    last["value"] = used
                    handle.value = used
                    if then is not None:
                        then(used)
                    self.message(self._out_of_range(handle, value, used), error=True)  # after the walk it starts

                self._settled(handle, value, bring_in)
                return
            last["value"] = value
            if ev.client is None or value not in (lo, hi) or abs(value - before) <= 2 * step + 1e-12:
                return

            def note() -> None:
                if self._gone() or float(handle.value) != value:
                    return
                end = "top" if value == hi else "bottom"
                self.message(f"{handle.label}: {number_text(value)} is the {end} of its range ({number_text(lo)} to "
                             f"{number_text(hi)}); a value typed beyond it is taken as {number_text(value)}")

            timer = threading.Timer(BOUND_NOTE_S, note)
            timer.daemon = True
            timer.start()

        handle.on_update(changed)
