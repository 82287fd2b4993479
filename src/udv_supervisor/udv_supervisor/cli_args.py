"""argparse types of the ``udv`` commands: a bad value stops a command before it runs, naming the
argument (``udv sim: error: argument --seed: must be in 0..2147483647, got -1``, exit 2)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from udv_model import config


def seed(text: str) -> int:
    """A run's seed: an integer in 0..SEED_MAX (the noise streams take no other)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= v <= config.SEED_MAX:
        raise argparse.ArgumentTypeError(f"must be in 0..{config.SEED_MAX}, got {v}")
    return v


def positive(text: str) -> float:
    """A finite number > 0 (a duration, a count of cycles)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0.0):
        raise argparse.ArgumentTypeError(f"must be finite and > 0, got {text}")
    return v


def out_file(text: str) -> str:
    """A file to write: its directory must exist, checked before the run whose result it holds."""
    path = Path(text).expanduser()
    if not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text}: the directory {path.parent} does not exist")
    return str(path)
