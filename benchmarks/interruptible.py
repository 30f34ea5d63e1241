"""The benchmarks' entry point: exit with ``main()``'s status, and on Ctrl-C with one line on
stderr and the CLI's ``EXIT_INTERRUPTED`` (130), not a traceback.

    if __name__ == "__main__":
        from interruptible import run
        run(main)

(A script run as ``python benchmarks/NAME.py`` finds this module beside it.)
"""
from __future__ import annotations

import sys
from typing import Callable

from epigraph_vo.cli import EXIT_INTERRUPTED


def run(main: Callable[[], int | None], message: str = "interrupted") -> None:
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        print(message, file=sys.stderr)
        sys.exit(EXIT_INTERRUPTED)
