"""User-facing errors: anything a user can fix by editing a file or a flag.

The CLI turns a `UserError` into a one-paragraph message and exit code 2, with no traceback.
Everything else is a bug and keeps its traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """An error caused by user input (a YAML file, a URDF, a CLI flag, a checkpoint).

    The message must name the file, the key or element, and the valid choices where there are any.
    """


def did_you_mean(name: str, choices: list[str] | tuple[str, ...]) -> str:
    """A short hint listing the valid choices, closest first."""
    import difflib

    close = difflib.get_close_matches(name, choices, n=1)
    hint = f" Did you mean '{close[0]}'?" if close else ""
    return f"Valid choices: {', '.join(sorted(choices))}.{hint}"
