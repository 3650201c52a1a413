"""Docs that could drift are checked against the code."""

from __future__ import annotations

import re
from pathlib import Path

from modbot.envs import make_env

DOCS = Path(__file__).resolve().parents[1] / "docs"
README = Path(__file__).resolve().parents[1] / "README.md"


def test_observation_table_matches_the_layout():
    text = (DOCS / "environment.md").read_text()
    section = text.split("## Observation")[1].split("##")[0]
    rows = re.findall(r"^\| (\d+):(\d+) \| `(\w+)` \| ([^|]+) \|", section, re.M)
    documented = [(int(a), int(b), name, unit.strip()) for a, b, name, unit in rows]
    env = make_env("paper")
    actual = [(s.start, s.stop, s.name, s.unit) for s in env.observation_slices]
    assert documented == actual


def test_readme_starts_with_the_two_commands():
    text = README.read_text()
    commands = re.findall(r"```(?:bash|sh)\n(.*?)```", text, re.S)
    assert commands[0].strip().startswith("tools/venv.sh modbot")
    ci = (Path(__file__).resolve().parents[1] / ".ci" / "run").read_text()
    test_command = commands[1].strip()
    assert test_command in ci  # .ci/run calls exactly the README's test command
