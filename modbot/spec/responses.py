"""Specs: the names of the closed loop's responses (modbot/faults/respond.py), in a module of
their own so that the study spec, the CLI and the report name them without importing the loop
(or pydantic)."""

from __future__ import annotations

from typing import Literal, get_args

Response = Literal["none", "oracle", "diagnosed", "oracle-late"]
RESPONSES: tuple[str, ...] = get_args(Response)
