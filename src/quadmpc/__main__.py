"""``python -m quadmpc``: the same command line as ``quadmpc``."""

from __future__ import annotations

import sys

from quadmpc.cli import main

if __name__ == "__main__":
    sys.exit(main())
