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


# The most any count flag may ask for: beyond it a run would not finish or not fit in memory.
COUNT_LIMIT = 10**9


def count_arg(text: str) -> int:
    """An argparse type: a count of things to do (episodes, steps, states, rounds, workers):
    an integer from 1 to COUNT_LIMIT."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if not 1 <= value <= COUNT_LIMIT:
        raise argparse.ArgumentTypeError(f"must be from 1 to {COUNT_LIMIT:,}, got {value}")
    return value


def file_out_arg(text: str) -> str:
    """An argparse type: a file to write, refused at once where it names an existing folder
    (else the command would do its work first and fail at the write)."""
    from pathlib import Path

    if not text:
        raise argparse.ArgumentTypeError("an empty path")
    if Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder: name a file to write")
    return text


def folder_out_arg(text: str) -> str:
    """An argparse type: a folder to write into, refused at once where it names a file."""
    from pathlib import Path

    if not text:
        raise argparse.ArgumentTypeError("an empty path")
    if Path(text).exists() and not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file: name a folder to write into")
    return text
