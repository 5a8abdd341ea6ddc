"""``python -m keepaway_lite ...``: see :mod:`keepaway_lite.cli`."""
from __future__ import annotations

from keepaway_lite.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
