"""
A small memo: the last values of a pure function by their (hashable) inputs.

The planner remembers what a replan asks for again and again (the lead-ins of
:mod:`.escape`, the tangent graphs of :mod:`.route`). A :class:`Memo` keeps
the last ``size`` of them, least recently used first out, and is safe to
share between threads (one lock around each look-up and store).
"""

import collections
import threading
from typing import Any, Hashable, Tuple


class Memo:
    """The last ``size`` values by key (thread-safe)."""

    def __init__(self, size: int) -> None:
        """Keep at most ``size`` values."""
        self.size = size
        self._values: 'collections.OrderedDict[Hashable, Any]' = collections.OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: Hashable) -> Tuple[bool, Any]:
        """Return ``(found, value)`` (``value`` is ``None`` when not found)."""
        with self._lock:
            if key not in self._values:
                return False, None
            self._values.move_to_end(key)
            return True, self._values[key]

    def put(self, key: Hashable, value: Any) -> None:
        """Remember ``value``; the least recently used beyond :attr:`size` are dropped."""
        with self._lock:
            self._values[key] = value
            self._values.move_to_end(key)
            while len(self._values) > self.size:
                self._values.popitem(last=False)
