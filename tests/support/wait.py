"""Waiting for a condition instead of sleeping for a guess.

A test that sleeps a fixed time before it asserts passes on an idle machine and fails
on a loaded one; a test that waits for the condition itself (with a generous deadline)
passes on both and fails only when the condition never comes. Every poll in the suite
goes through :func:`wait_until`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

#: Between two looks: short enough not to add latency, long enough not to spin a core.
POLL_S = 0.02


def wait_until(
    predicate: Callable[[], T | None], timeout_s: float, what: str, *, poll_s: float = POLL_S
) -> T:
    """The first truthy value of ``predicate()``, looked at every ``poll_s`` seconds.

    Raises AssertionError naming ``what`` and the last value seen if none came within
    ``timeout_s`` (a deadline to catch a hang, not a speed requirement: make it generous).
    Exceptions from ``predicate`` are not caught: a predicate that fails, fails the test.
    """
    deadline = time.monotonic() + timeout_s
    while True:
        value = predicate()
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(
                f"timed out after {timeout_s:g} s waiting for {what}; last seen: {value!r}"
            )
        time.sleep(poll_s)
