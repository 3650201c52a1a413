"""Command-line interface: `modbot ...` (main.py), its training and fault commands."""

from __future__ import annotations

import argparse


def seed_arg(text: str) -> int:
    """An argparse type: a seed in [0, 2^32), which NumPy and torch both take."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 0 <= value < 2**32:
        raise argparse.ArgumentTypeError(f"{value} is outside [0, 2^32)")
    return value
