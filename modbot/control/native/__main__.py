"""`python -m modbot.control.native [build|path]` (tools/venv.sh runs `build` after installing)."""

import sys

from modbot.control.native import main

sys.exit(main())
