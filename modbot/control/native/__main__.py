"""`python -m modbot.control.native [build|path]`: build the torque law, or print where it is
cached (`python -m modbot.compiled` builds every compiled part; tools/venv.sh runs that)."""

import sys

from modbot.control.native import NativeUnavailable, build, library_path

try:
    if sys.argv[1:2] == ["path"]:
        print(library_path()[0])
    else:
        print(f"modbot: compiled torque law ready: {build()}", file=sys.stderr)
except NativeUnavailable as err:
    print(f"modbot: the compiled torque law is unavailable ({err}); modbot will use the Python "
          "law.", file=sys.stderr)
    sys.exit(1)
