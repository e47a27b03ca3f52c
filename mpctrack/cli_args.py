"""Argument types shared by the command-line modules (``cli.py``, ``compare_cli.py``)."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable


def positive_int(name: str, minimum: int = 1) -> Callable[[str], int]:
    """An argparse type: an integer ≥ ``minimum``, named ``name`` in its error."""
    def conv(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be an integer, got {text!r}") from None
        if v < minimum:
            raise argparse.ArgumentTypeError(f"{name} must be >= {minimum}, got {v}")
        return v
    return conv


def positive_float(name: str) -> Callable[[str], float]:
    """An argparse type: a finite number > 0, named ``name`` in its error."""
    def conv(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"{name} must be a positive number, got {text!r}")
        return v
    return conv


def split_top(text: str) -> list[str]:
    """Split at commas outside brackets and quotes (``[1,2],[3,4]`` is two values; a planner
    label ``nmpc[horizon=20,solver=rti]`` is one)."""
    parts, depth, quote, cur = [], 0, "", []
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append("".join(cur))
            cur = []
            continue
        cur.append(ch)
    parts.append("".join(cur))
    return [p.strip() for p in parts]
