"""What the command lines share: the usage error, the parser raising it, and the checks and parsers of
option values (``NAME=VALUE`` lists, number lists, seeds, finite numbers, figure files), and strict JSON output.
Used by :mod:`explorer.cli` and :mod:`explorer.analysis.cli`."""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from .files import FIGURE_FORMATS, check_output_file
from .jsonio import dumps_strict

__all__ = ["UsageError", "Parser", "param_list", "print_json", "number_list", "check_seed", "finite_option",
           "check_figure", "walk_settings", "emit", "roa_summary", "MAX_LIST_VALUES"]

MAX_LIST_VALUES = 10_000  # START:STOP:STEP lists (speeds, noise levels, mass changes)


class UsageError(Exception):
    """Bad command-line input (exit status 2)."""


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are :class:`UsageError` (exit status 2, one line)."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{self.prog}: {message} (see --help)")


def param_list(items: Sequence[str] | None, option: str = "--param") -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items or ():
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise UsageError(f"{option} expects NAME=VALUE, got {item!r}")
        try:
            out[name.strip()] = float(value)
        except ValueError:
            raise UsageError(f"{option} {name}: {value!r} is not a number") from None
        if not math.isfinite(out[name.strip()]):
            raise UsageError(f"{option} {name}: {value!r} is not a finite number")
    return out


def print_json(obj: object) -> None:
    """Print one strict JSON object (non-finite numbers as ``null``)."""
    print(dumps_strict(obj))


def number_list(text: str, option: str, *, limit: int = MAX_LIST_VALUES) -> list[float]:
    """``START:STOP:STEP`` (inclusive, STEP > 0, STOP >= START) or a comma list of finite numbers; at most
    ``limit`` values, counted before any is made."""
    try:
        if ":" in text:
            a, b, c = (float(x) for x in text.split(":"))
            if not (c > 0 and b >= a and all(map(math.isfinite, (a, b, c)))):
                raise ValueError
            count = math.floor((b - a) / c + 1e-9) + 1
            if count > limit:
                raise UsageError(f"{option} {text}: {count:,} values, more than the limit of {limit:,}; use a larger "
                                 "STEP")
            return [round(a + i * c, 10) for i in range(count)]
        vals = [float(x) for x in text.split(",")]
        if not vals or not all(math.isfinite(v) for v in vals):
            raise ValueError
        if len(vals) > limit:
            raise UsageError(f"{option}: {len(vals):,} values, more than the limit of {limit:,}")
        return vals
    except ValueError:
        raise UsageError(f"{option} expects START:STOP:STEP (STEP > 0, STOP >= START) or a comma list of finite "
                         f"numbers, got {text!r}") from None


def check_seed(seed: int | None, option: str = "--seed") -> int | None:
    if seed is not None and seed < 0:
        raise UsageError(f"{option} must be a whole number >= 0, got {seed}")
    return seed


def finite_option(value: float | None, option: str, *, positive: bool = False, unit: str = "") -> None:
    if value is None:
        return
    if not math.isfinite(value) or (positive and not value > 0):
        raise UsageError(f"{option} must be a {'positive' if positive else 'finite'} number{unit}, got {value}")


def walk_settings(args: argparse.Namespace) -> tuple[dict[str, float], dict[str, float]]:
    """The checks of ``simulate``'s walk options shared by every model (terrain, seed, gains, torque limit) and the
    plant's and the controller's parameter overrides (``--param``, ``--controller-param``)."""
    if not math.isfinite(args.terrain_sigma) or args.terrain_sigma < 0:
        raise UsageError(f"--terrain-sigma must be a finite number of cm >= 0, got {args.terrain_sigma}")
    check_seed(args.seed)
    finite_option(args.kp, "--kp: Kp", positive=True)
    finite_option(args.kd, "--kd: Kd", positive=True)
    finite_option(args.torque_limit, "--torque-limit", positive=True, unit=" of N m")
    return param_list(args.param), param_list(args.controller_param, "--controller-param")


def check_figure(path: Path | str | None, option: str = "--plot") -> None:
    if path is not None:
        check_output_file(path, option, formats=FIGURE_FORMATS)


def emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    """The analyses' one output rule: ``--json`` prints one JSON object, otherwise the text."""
    if args.json:
        print_json(payload)
    else:
        print(text)


def roa_summary(label: str, args: argparse.Namespace, res: Any) -> str:
    """The one-line text output of ``roa`` (a two-link or an n-DOF region)."""
    return (f"{label} at {args.phase:g} % ({args.method}): tightest bound {res.tightest_bound:+.5f} rad/s (lower "
            f"{res.tightest_lower:+.5f}, upper {res.tightest_upper:+.5f}), area {res.area:.5f} rad rad/s, "
            f"{res.evaluations} starts in {res.seconds:.2f} s")
