"""Stage timings: milliseconds since a ``time.perf_counter()`` reading."""
from __future__ import annotations

import time


def ms_since(tic: float) -> float:
    """Milliseconds elapsed since ``tic``, a ``time.perf_counter()`` reading."""
    return (time.perf_counter() - tic) * 1e3
