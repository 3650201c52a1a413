"""Config stage: YAML files → validated, frozen pydantic models, with errors a user can act on.

We use pydantic (v2) as the validator: it checks types and ranges, forbids unknown keys and
freezes the result, which is the job we would otherwise hand-write. This module only turns its
errors into one paragraph that names the file, the key, and the valid choices.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationError

from modbot.errors import UserError, did_you_mean

PACKAGE = Path(__file__).resolve().parents[1]
# The shipped scenarios are package data (modbot/scenarios/, which the repository's top-level
# scenarios/ links to), so an installed wheel finds them as a checkout does.
SCENARIOS_DIR = PACKAGE / "scenarios"
PACKAGE_EXAMPLES = PACKAGE / "examples"  # shipped policies
# Folders searched before the shipped scenarios when a scenario is named (not a path):
# $MODBOT_SCENARIOS, separated by os.pathsep, each laid out like scenarios/ (tasks/, faults/...).
SCENARIOS_ENV = "MODBOT_SCENARIOS"


def scenario_roots() -> list[Path]:
    """Where named scenarios are looked up, first match wins: the user's folders, then modbot's."""
    user = [Path(p).expanduser() for p in os.environ.get(SCENARIOS_ENV, "").split(os.pathsep) if p]
    return [*user, SCENARIOS_DIR]

M = TypeVar("M", bound=BaseModel)

# A name that modbot turns into a file or folder name (run folders, checkpoints, traces): letters,
# digits and _ . + -, not starting with a dot, at most 100 characters. No separators, so that
# a name like `../..` or `/tmp/x` cannot write outside the folder it belongs in.
SAFE_NAME_PATTERN = r"^[A-Za-z0-9_+-][A-Za-z0-9_.+-]{0,99}$"
SafeName = Annotated[str, StringConstraints(pattern=SAFE_NAME_PATTERN)]
# A seed NumPy and torch both take: [0, 2^32).
Seed = Annotated[int, Field(ge=0, lt=2**32)]


def safe_file_name(text: str) -> str:
    """`text` as a file name: every character outside SafeName's set becomes `_`."""
    name = "".join(ch if ch.isascii() and (ch.isalnum() or ch in "_.+-") else "_" for ch in text)
    return ("_" + name if name.startswith(".") or not name else name)[:100]


class StrictModel(BaseModel):
    """Base of every config object: unknown keys are errors, values are immutable."""

    # No NaN or infinity in any number: a NaN weight would make every return NaN. Strict types:
    # YAML's `"false"` stays a string (not a true bool), `true` is no seed and `3.5` no count;
    # a whole number is still a valid float.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=True)


def _model_at(model: type[BaseModel], loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model class that owns the key at `loc` (for listing valid keys)."""
    current: Any = model
    for part in loc[:-1]:
        origin, args = getattr(current, "__origin__", None), getattr(current, "__args__", ())
        if origin is dict and len(args) == 2:  # agents.A.…: the mapping's value type
            current = args[1]
            continue
        if origin in (list, tuple) and args:  # seeds.0.…: the item type
            current = args[0]
            continue
        if isinstance(part, int) or not (isinstance(current, type)
                                          and issubclass(current, BaseModel)):
            continue
        field = current.model_fields.get(part)
        if field is None:
            return None
        current = field.annotation
        # Unwrap Optional[...] / X | None (not a mapping's or a list's own arguments).
        if getattr(current, "__origin__", None) not in (dict, list, tuple):
            for arg in getattr(current, "__args__", ()) or ():
                if isinstance(arg, type) and issubclass(arg, BaseModel):
                    current = arg
    if isinstance(current, type) and issubclass(current, BaseModel):
        return current
    return None


def format_validation_error(exc: ValidationError, model: type[BaseModel], source: str) -> str:
    lines = []
    for err in exc.errors():
        loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p.startswith("function")))
        key = ".".join(str(p) for p in loc) or "(top level)"
        if err["type"] == "extra_forbidden":
            owner = _model_at(model, loc)
            valid = list(owner.model_fields) if owner else []
            lines.append(f"unknown key '{key}'." + (f" {did_you_mean(str(loc[-1]), valid)}"
                                                     if valid else ""))
        elif err["type"] == "string_pattern_mismatch" and err.get("ctx", {}).get(
                "pattern") == SAFE_NAME_PATTERN:
            lines.append(f"key '{key}': {err.get('input')!r} is not a safe name (modbot makes "
                         "files of it): use letters, digits and _ . + -, not starting with a "
                         "dot, no path separators, at most 100 characters")
        else:
            message = err["msg"].removeprefix("Value error, ")  # pydantic's wording, not ours
            lines.append(f"key '{key}': {message} (got {err.get('input')!r})")
    return f"{source}: " + "; ".join(lines)


def validate(model: type[M], data: Any, source: str) -> M:
    """Validate a plain dict against `model`; raise `UserError` naming `source` and the key."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise UserError(format_validation_error(exc, model, source)) from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """yaml.SafeLoader that refuses a key given twice in one mapping (plain YAML keeps the last
    silently: two agents named A would become one)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if not isinstance(key, (str, int, float, bool)) and key is not None:
                # A mapping or list as a key (`{{}}`, `? [a, b]`): no config key is one, and
                # the set below would raise a TypeError.
                raise yaml.constructor.ConstructorError(
                    None, None, f"a key must be a name, not a {type(key).__name__}",
                    key_node.start_mark)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} appears twice in one mapping", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep)


def read_yaml(path: str | os.PathLike) -> dict[str, Any]:
    """A YAML file's top-level mapping; any decoding, syntax or shape problem is a UserError
    naming the file."""
    path = Path(path)
    if not path.is_file():
        raise UserError(f"Config file not found: {path}")
    try:
        data = yaml.load(path.read_text(encoding="utf-8"), Loader=_UniqueKeyLoader)
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start}).") from None
    except yaml.YAMLError as exc:
        raise UserError(f"{path}: not valid YAML ({exc}).") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise UserError(f"{path}: the top level must be a mapping of keys, got {type(data).__name__}.")
    return data


def resolve_scenario(name_or_path: str | os.PathLike, folder: str) -> Path:
    """A scenario by path, or by name (without `.yaml`) inside `<root>/<folder>/` for each of
    `scenario_roots()`."""
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        if not path.is_file():
            raise UserError(f"Config file not found: {path}")
        return path
    roots = scenario_roots()
    for root in roots:
        candidate = root / folder / f"{name_or_path}.yaml"
        if candidate.is_file():
            return candidate
    # Every name, nested ones too (grasp/two-sac), so that the suggestion can be one of them.
    names = sorted({p.relative_to(root / folder).with_suffix("").as_posix()
                    for root in roots for p in (root / folder).rglob("*.yaml")})
    where = ", ".join(str(root / folder) for root in roots)
    raise UserError(f"No {folder} scenario '{name_or_path}' (looked in {where}). "
                    f"{did_you_mean(str(name_or_path), names)}")


class MergeConflict:
    """A mapping merged onto a value that is not one (`train: []` in a file under a `--steps`
    flag, `env: learn` under study overrides `{env: {...}}`): neither may win silently, so the
    merge leaves this, which no schema accepts, and validation names the key and both values."""

    def __init__(self, base: Any, override: dict[str, Any]):
        self.base, self.override = base, override

    def __repr__(self) -> str:
        return f"{self.base!r}, with the mapping {self.override!r} merged onto it"


def deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """`override` on top of `base`, recursively for nested mappings."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = deep_merge(out[key], value)
        elif isinstance(value, dict) and out.get(key) is not None:
            out[key] = MergeConflict(out[key], value)
        else:
            out[key] = value
    return out


def read_format_json(path: str | os.PathLike, fmt: str, model: type[M], what: str,
                     maker: str) -> M:
    """A JSON file that modbot wrote, with key 'format' == `fmt`, validated as `model`; every
    failure (missing, unreadable, another format, a bad field) a UserError naming the file.
    `what` names the kind of file, `maker` the command that makes one."""
    import json

    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: no such {what} (make one with `{maker}`).") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UserError(f"{path}: not a readable {what} ({exc}).") from None
    if not isinstance(data, dict) or data.get("format") != fmt:
        raise UserError(f"{path}: not a modbot {what} (key 'format' must be '{fmt}').")
    return validate(model, data, str(path))
