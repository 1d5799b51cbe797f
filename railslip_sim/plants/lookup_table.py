# SPDX-License-Identifier: Apache-2.0
"""A one-dimensional look-up table on a uniform grid, odd-extended: the form in which Sec. 3
gives the plant's disturbances ("modelled by look-up tables")."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np


@dataclass(frozen=True)
class OddLookupTable:
    """y(x) by linear interpolation of samples at x = 0, dx, 2 dx, ...; y(-x) = -y(x).

    Beyond the last sample the last segment is extrapolated linearly (a NaN or infinite x gives a NaN or
    infinite y, as the compiled plant's look-up does). Evaluation is O(1) and uses plain floats (it sits in
    the plant's RK4 loop).

    Attributes
    ----------
    dx : float
        Grid spacing (> 0), in the unit of x.
    values : tuple[float, ...]
        y at x = 0, dx, ..., (n-1) dx; at least two samples, values[0] must be 0 (odd table).
    """

    dx: float
    values: tuple[float, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "values", tuple(float(v) for v in self.values))
        if not (math.isfinite(self.dx) and self.dx > 0.0):
            raise ValueError(f"OddLookupTable.dx must be finite and > 0, got {self.dx!r}")
        if len(self.values) < 2 or not all(math.isfinite(v) for v in self.values):
            raise ValueError("OddLookupTable needs at least two finite samples")
        if self.values[0] != 0.0:
            raise ValueError("OddLookupTable.values[0] must be 0 (the table is odd in x)")

    @classmethod
    def sample(cls, func: Callable[[np.ndarray], np.ndarray], x_max: float, n: int) -> "OddLookupTable":
        """Tabulate func at n points on [0, x_max] (func(0) is forced to 0)."""
        x = np.linspace(0.0, x_max, n)
        y = np.asarray(func(x), dtype=float)
        y[0] = 0.0
        return cls(dx=x_max / (n - 1), values=tuple(y))

    def __call__(self, x: float) -> float:
        a = abs(x)
        pos = a / self.dx
        last = len(self.values) - 2
        i = int(pos) if pos < last else last  # a NaN or infinite x: the last segment (NaN or inf), as compiled._table
        y0 = self.values[i]
        y = y0 + (self.values[i + 1] - y0) * (pos - i)
        return y if x >= 0.0 else -y
