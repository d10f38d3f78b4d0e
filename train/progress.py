"""Phase messages and progress bars of the experiment commands (demo, train, evaluate).

Every phase that can last more than a moment announces itself on stderr, stamped with the
seconds since the command began (``[  12.3 s] warm start: ...``), and a long one shows a
tqdm bar, also on stderr; stdout keeps the results (tables, saved paths). A command's
clock starts when its outermost :func:`timed` function is entered, so that ``demo``'s
training and evaluation share one clock.

:func:`compile_models` compiles (or loads) the control-period kernel of each friction model
before it is first needed; the library says which it compiles.
"""

from __future__ import annotations

import functools
import sys
import time

from tqdm import tqdm

_IMPORTED = time.perf_counter()
_start: float | None = None  # the running command's start, None outside any command


def timed(func):
    """Decorator of a command: its messages count seconds from its start, or from the
    start of the command that called it."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        global _start
        outer = _start is None
        if outer:
            _start = time.perf_counter()
        try:
            return func(*args, **kwargs)
        finally:
            if outer:
                _start = None

    return wrapper


def elapsed() -> float:
    """Seconds since the running command began (since this module's import outside one)."""
    return time.perf_counter() - (_IMPORTED if _start is None else _start)


def stamp() -> str:
    """The time stamp of a message, ``[  12.3 s]``."""
    return f"[{elapsed():7.1f} s]"


def say(message: str) -> None:
    """Print ``message`` on stderr after its time stamp."""
    print(f"{stamp()} {message}", file=sys.stderr, flush=True)


def bar(total: int, desc: str, unit: str) -> tqdm:
    """A tqdm bar on stderr over ``total`` ``unit``s; counts are shown in full
    (``405504/405504``), never abbreviated."""
    return tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)


def bar_over(items, desc: str, unit: str) -> tqdm:
    """:func:`bar` iterating over ``items`` (a sequence)."""
    return tqdm(items, desc=desc, unit=unit, file=sys.stderr, dynamic_ncols=True)


def compile_models(models) -> None:
    """Compile, or load from numba's disk cache, the control-period kernel of each friction
    model (by name) before the work starts (:func:`envs.control_period.compile_ahead`); the
    library says on stderr which kernel it compiles, and nothing when it loads them."""
    from envs.control_period import compile_ahead

    compile_ahead(models)
