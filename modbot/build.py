"""Build every compiled part of modbot once (tools/venv.sh runs this after installing):
`python -m modbot.build`; `--fingerprint` prints a hash of every part's source (the setup
script rebuilds when it changes). It sits above the stages so that modbot.compiled (the cache,
used by each stage's own compiled part) imports none of them."""

from __future__ import annotations

import hashlib
import sys

from modbot.compiled import PARTS, NativeUnavailable, build_extension


def fingerprint() -> str:
    digest = hashlib.sha256()
    for name, (source, _, _) in sorted(PARTS.items()):
        digest.update(name.encode() + b"\0" + source.read_bytes())
    return digest.hexdigest()


def main(argv: list[str] | None = None) -> int:
    """Build every compiled part; 1 if one cannot be built (tools/venv.sh calls this)."""
    argv = sys.argv[1:] if argv is None else argv
    if argv == ["--fingerprint"]:
        print(fingerprint())
        return 0
    from modbot.control import native

    builders = {"modbot_torque_law": native.build}
    failed = 0
    for name, (_, what, fallback) in PARTS.items():
        build = builders.get(name, lambda name=name: build_extension(name))
        try:
            print(f"modbot: {what}, compiled: {build()}", file=sys.stderr)
        except NativeUnavailable as err:
            print(f"modbot: {what} could not be compiled ({err}); modbot will use the "
                  f"{fallback}.", file=sys.stderr)
            failed = 1
    return failed


if __name__ == "__main__":
    sys.exit(main())
