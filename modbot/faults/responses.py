"""Faults stage: the names of the closed loop's responses (modbot.faults.respond), in a module
of their own so that the CLI and the study spec name them without importing the loop."""

from __future__ import annotations

from typing import Literal, get_args

Response = Literal["none", "oracle", "diagnosed", "oracle-late"]
RESPONSES: tuple[str, ...] = get_args(Response)
