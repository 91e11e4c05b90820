"""A growable table of equal-length numpy columns: append chunks at the back, drop at the front.

The node's stages keep their recent samples in these (amortised O(1) per sample, no Python object
per sample). Views returned by :meth:`Columns.col` are valid until the next append or drop.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import DTypeLike, NDArray


class Columns:
    """Columns named at construction, each with its dtype; ``base``: samples dropped so far (so
    ``base + i`` numbers a sample for the whole stream)."""

    __slots__ = ("_data", "_hi", "_lo", "base")

    def __init__(self, dtypes: Mapping[str, DTypeLike], capacity: int = 256) -> None:
        self._data = {k: np.empty(capacity, dtype=dt) for k, dt in dtypes.items()}
        self._lo = 0
        self._hi = 0
        self.base = 0

    def __len__(self) -> int:
        return self._hi - self._lo

    @property
    def end(self) -> int:
        """Stream number of the next sample to be appended."""
        return self.base + len(self)

    def col(self, name: str) -> NDArray[Any]:
        """The live part of column ``name``."""
        return self._data[name][self._lo:self._hi]

    def last(self, name: str) -> Any:
        return self._data[name][self._hi - 1]

    def append(self, cols: Mapping[str, Any]) -> None:
        """Append a chunk (every column, equal lengths; scalars are broadcast)."""
        n = next((len(v) for v in cols.values() if np.ndim(v)), 1)
        if n == 0:
            return
        self._reserve(n)
        for k, arr in self._data.items():
            arr[self._hi:self._hi + n] = cols[k]
        self._hi += n

    def drop_front(self, n: int) -> None:
        """Forget the ``n`` oldest samples."""
        n = max(0, min(int(n), len(self)))
        self._lo += n
        self.base += n
        if self._lo == self._hi:
            self._lo = self._hi = 0

    def keep_from(self, stream_index: int) -> None:
        """Forget every sample numbered below ``stream_index``."""
        self.drop_front(stream_index - self.base)

    def _reserve(self, n: int) -> None:
        cap = len(next(iter(self._data.values())))
        live = self._hi - self._lo
        if self._hi + n <= cap:
            return
        new_cap = cap if live + n <= cap // 2 else max(2 * cap, live + n)
        for k, arr in self._data.items():
            fresh = np.empty(new_cap, dtype=arr.dtype) if new_cap != cap else arr
            fresh[:live] = arr[self._lo:self._hi]
            self._data[k] = fresh
        self._lo, self._hi = 0, live


__all__ = ["Columns"]
