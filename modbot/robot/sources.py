"""Where robot files live: `example-robot-data` through its installed package, `package://` URIs.

No install path is hard-coded: the share folder of `example-robot-data` is found from the
installed distribution's own file list.
"""

from __future__ import annotations

import os
from functools import cache
from importlib import metadata
from pathlib import Path

from modbot.errors import UserError

ERD_PREFIX = "example-robot-data:"  # "example-robot-data:panda_description/urdf/panda.urdf"


@cache
def example_robot_data_dir() -> Path:
    """The `share/example-robot-data` folder of the installed `example-robot-data` package."""
    try:
        dist = metadata.distribution("example-robot-data")
    except metadata.PackageNotFoundError:
        raise UserError("The package 'example-robot-data' is not installed; "
                        "install modbot's dependencies (see README).") from None
    for file in dist.files or ():
        parts = Path(file).parts
        if "example-robot-data" in parts and "robots" in parts:
            share = parts[: parts.index("example-robot-data") + 1]
            return Path(dist.locate_file(Path(*share)))
    raise UserError("The installed 'example-robot-data' has no robots/ folder.")


def resolve_urdf(source: str | os.PathLike) -> Path:
    """Turn `example-robot-data:<relative path>` or a file path into an existing URDF path."""
    text = str(source)
    if text.startswith(ERD_PREFIX):
        path = example_robot_data_dir() / "robots" / text[len(ERD_PREFIX):]
        if not path.is_file():
            available = sorted(p.name for p in (example_robot_data_dir() / "robots").iterdir())
            raise UserError(f"No URDF '{text}' in example-robot-data ({path} does not exist). "
                            f"Robot folders there: {', '.join(available)}.")
        return path
    path = Path(text).expanduser()
    if not path.is_file():
        raise UserError(f"URDF file not found: {path}")
    return path.resolve()


def resolve_package_uri(uri: str, urdf_path: Path) -> Path:
    """Resolve a mesh `filename` from a URDF: `package://pkg/rel`, `file://abs`, or relative."""
    if uri.startswith("file://"):
        return Path(uri[len("file://"):])
    if not uri.startswith("package://"):
        return (urdf_path.parent / uri).resolve()
    package, _, rel = uri[len("package://"):].partition("/")
    candidates = []
    # A folder named like the package above the URDF (the usual ROS layout).
    for parent in urdf_path.resolve().parents:
        if parent.name == package:
            candidates.append(parent / rel)
    for root in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if root:
            candidates.append(Path(root) / package / rel)
    if package == "example-robot-data":
        candidates.append(example_robot_data_dir() / rel)
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    # Missing meshes are reported by the world builder, which knows whether it needs them.
    return candidates[0] if candidates else urdf_path.parent / rel
