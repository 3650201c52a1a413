"""Build the API reference of modbot's public names (modbot.api and modbot.__all__) from their
docstrings with pdoc, as HTML in a folder (default docs/api-reference/, not committed).

    tools/venv.sh python tools/api_reference.py [--out DIR]

tests/test_api.py builds it too, so a docstring that pdoc cannot render fails the suite.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def build(out: Path) -> list[Path]:
    import os

    # pdoc blocks subprocesses while importing; MuJoCo's GLFW loader starts one to read its
    # version, and its import fails without it.
    os.environ.setdefault("PDOC_ALLOW_EXEC", "1")
    import pdoc

    out.mkdir(parents=True, exist_ok=True)
    pdoc.pdoc("modbot.api", output_directory=out)
    return sorted(out.rglob("*.html"))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("docs/api-reference"))
    args = parser.parse_args()
    pages = build(args.out)
    print(f"wrote {len(pages)} pages to {args.out} (open {args.out / 'modbot' / 'api.html'})")
