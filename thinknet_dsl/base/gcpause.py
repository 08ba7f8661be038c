"""Pausing Python's cycle collector while the front end builds the IR.

Parsing and checking allocate hundreds of thousands of small objects that form no reference
cycles; left running, the collector rescans the growing heap again and again, which costs more
than the work itself on large knowledge bases (measured in `bench/compile.py`).
"""

from __future__ import annotations

import gc
from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def paused() -> Iterator[None]:
    """Run the block with the cycle collector off, restoring its state afterwards."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
