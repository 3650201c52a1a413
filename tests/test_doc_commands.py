"""Every command the docs show still exists: each `modbot ...` command in the README, docs/ and
the shipped examples' READMEs names a real subcommand, `--help` of it works, and every flag it
shows is one that subcommand takes; every `tools/...` script it names is in tools/. Run in this
process (argparse's --help exits), so the whole check takes seconds."""

from __future__ import annotations

import contextlib
import io
import re
from functools import lru_cache
from pathlib import Path

import pytest

from modbot.cli.bench_cmds import BENCHMARKS, run_benchmark
from modbot.cli.main import build_parser

ROOT = Path(__file__).resolve().parents[1]
DOCS = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md"),
               *(ROOT / "modbot" / "examples").glob("*/README.md")])
FENCE = re.compile(r"```[^\n]*\n(.*?)```", re.S)
INLINE = re.compile(r"`([^`\n]+(?:\n[^`\n]+)?)`")  # a span may wrap onto a second line
COMMAND = re.compile(r"(?:^|[\s(])modbot((?:[ \t]+[^\s|;&)`]+)+)")
TOOL = re.compile(r"(?:^|[\s(`])(tools/[\w./-]+\.(?:py|sh))")


def _snippets(text: str) -> list[str]:
    blocks = FENCE.findall(text)
    rest = FENCE.sub("", text)
    lines = [line for block in blocks for line in block.splitlines()]
    return lines + [span.replace("\n", " ") for span in INLINE.findall(rest)]


def _documented() -> tuple[set[tuple[str, ...]], set[str]]:
    commands, tools = set(), set()
    for doc in DOCS:
        for snippet in _snippets(doc.read_text()):
            snippet = snippet.replace("\\", " ")
            for match in COMMAND.finditer(snippet):
                tokens = tuple(match.group(1).split())
                if tokens[0] not in ("...", "…"):  # `modbot ...`: any command, a placeholder
                    commands.add(tokens)
            tools.update(TOOL.findall(snippet))
    return commands, tools


COMMANDS, TOOLS = _documented()


def _subcommands(parser) -> dict:
    for action in parser._actions:  # argparse keeps subparsers here; no public accessor
        if action.__class__.__name__ == "_SubParsersAction":
            return action.choices
    return {}


def _path(tokens: tuple[str, ...]) -> tuple[str, ...]:
    """The longest run of subcommand names at the start of `tokens`."""
    parser, path = build_parser(), []
    for token in tokens:
        if path and path[0] == "bench" and token in BENCHMARKS:
            return (*path, token)
        choices = _subcommands(parser)
        if token not in choices:
            break
        path.append(token)
        parser = choices[token]
    return tuple(path)


@lru_cache(maxsize=None)
def _help(path: tuple[str, ...]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as exit_:
        if len(path) == 2 and path[0] == "bench" and path[1] in BENCHMARKS:
            run_benchmark(path[1], ["--help"])
        else:
            build_parser().parse_args([*path, "--help"])
    assert exit_.value.code == 0, f"modbot {' '.join(path)} --help exited {exit_.value.code}"
    return out.getvalue()


def test_the_docs_show_commands_at_all():
    # A change to the scan that found nothing would pass every test below.
    assert len(COMMANDS) > 50 and {"train", "evaluate", "study", "bench", "faults"} <= {
        c[0] for c in COMMANDS if c}


@pytest.mark.parametrize("tokens", sorted(COMMANDS), ids=lambda t: " ".join(t)[:60])
def test_a_documented_command_parses_and_takes_its_flags(tokens):
    path = _path(tokens)
    assert path, f"`modbot {' '.join(tokens)}`: {tokens[0]!r} is not a modbot command"
    text = _help(path)
    flags = {f.split("=")[0].strip("[](),.:;'\"") for f in tokens if f.lstrip("[").startswith("--")}
    unknown = sorted(f for f in flags if len(f) > 2 and not re.search(rf"{re.escape(f)}\b", text))
    assert not unknown, f"`modbot {' '.join(tokens)}`: modbot {' '.join(path)} has no {unknown}"


@pytest.mark.parametrize("tool", sorted(TOOLS))
def test_a_documented_tool_exists(tool):
    assert (ROOT / tool).is_file(), f"the docs name {tool}, which is not in the repository"
