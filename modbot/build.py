"""Build every compiled part of modbot once (tools/venv.sh runs this after installing):
`python -m modbot.build`. It sits above the stages so that modbot.compiled (the cache, used by
each stage's own compiled part) imports none of them."""

from __future__ import annotations

import sys

from modbot.compiled import NativeUnavailable, build_extension
from modbot.control import native


def main() -> int:
    """Build every compiled part; 1 if one cannot be built (tools/venv.sh calls this)."""
    parts = [("the controller's torque law", native.build, "Python law"),
             ("the PettingZoo step", lambda: build_extension("modbot_parallel_step"),
              "Python step"),
             ("the agents' actors", lambda: build_extension("modbot_compiled_actors"),
              "NumPy actors")]
    failed = 0
    for name, build, fallback in parts:
        try:
            print(f"modbot: {name}, compiled: {build()}", file=sys.stderr)
        except NativeUnavailable as err:
            print(f"modbot: {name} could not be compiled ({err}); modbot will use the "
                  f"{fallback}.", file=sys.stderr)
            failed = 1
    return failed


if __name__ == "__main__":
    sys.exit(main())
