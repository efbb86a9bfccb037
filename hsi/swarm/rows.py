"""The operations the swarm's decisions are written in, for N robots or for one.

Every rule of the decision core (`hsi.swarm.core`, and the rule modules it calls) is written
once, as a function over *rows*: one value per robot. The rows are held either as numpy arrays
(`MANY`: N robots, the vectorised kernel) or, for one robot, as plain Python numbers (`ONE`:
what a robot's own process runs, on a Raspberry Pi). Arithmetic and comparisons are Python's
operators on both; the few operations that are not are named here, twice, and nowhere else:

| operation                  | `MANY` (arrays)               | `ONE` (numbers)                     |
|----------------------------|-------------------------------|-------------------------------------|
| ``where(c, a, b)``         | ``np.where``                  | ``a if c else b``                   |
| ``minimum``, ``maximum``   | ``np.minimum``, ``np.maximum`` | ``min``, ``max``                    |
| ``atan2``, ``sin``, ``cos`` | numpy's                       | numpy's, on a number                |
| ``hypot(dx, dy, near)``    | `hypot_exact`                 | ``math.hypot``                      |
| ``not_``                   | ``np.logical_not``            | ``not``                             |
| ``any``                    | ``count_nonzero > 0``         | ``bool``                            |
| ``full(n, v)``, ``of(vs)`` | an array                      | the value                           |
| ``each(mask)``             | the row indices of the mask   | ``[0]`` or ``[]``                   |
| ``distinct(a, mask)``      | ``np.unique(a[mask])``        | ``[a]`` or ``[]``                   |
| ``take(table, k)``         | ``table[k]``, row by row      | ``table[k]``, a number              |
| ``get(a, k)``              | ``a[k]``                      | ``a``                               |
| ``copy(a)``, ``set(a, k, v)`` | a copy; ``a[k] = v`` in place | ``a``; ``v``                     |
| ``beam(a)``                | ``a[:, None]``                | ``a``                               |
| ``row_min``, ``row_max``   | over the last axis, per row   | over the one row's beams, a number  |

A row may also hold a scan (`hsi.swarm.safety`): one robot's beams as a 1-D array, N robots'
as an ``(N, beams)`` array; ``beam`` lines a row value up against them, ``row_min`` and
``row_max`` reduce them back to a row value (``inf`` and ``-inf`` for no beams).

Why not numpy for one robot too: a numpy call costs a few hundred nanoseconds whatever its size,
and one tick of one robot takes about a hundred of them, ten times the cost of the same
decisions on numbers (``scripts/bench_agent_tick.py``). The two columns agree bit for bit:
``atan2``, ``sin`` and ``cos`` are numpy's in both (numpy 2's ``arctan2`` is its own SIMD code,
not libm's: it differs from ``math.atan2`` by an ulp for about one argument in twelve, and a
heading error an ulp off is a different command), and numpy computes a number as it computes
every entry of an array; ``hypot``, where numpy may differ from ``math.hypot`` by an ulp, is only
ever compared with a bound, and is redone with ``math.hypot`` near it (`hypot_exact`).
``tests/swarm/test_kernel.py`` holds N robots in arrays against N robots of one, on recorded and
hostile inputs.

A batch from the bus (the world's odometry of every robot at one tick) is entries, not rows: it
may name a robot twice. `per_entry` hands it to a rule as row values, in groups with no row twice
(`by_occurrence`), so each robot's entries are decided in the order its own process would hear them.
"""

from __future__ import annotations

import math
import operator

import numpy as np

from hsi.geometry import hypot_exact


class Many:
    """N robots: every row value is an array of N entries."""

    where = staticmethod(np.where)
    minimum = staticmethod(np.minimum)
    maximum = staticmethod(np.maximum)
    atan2 = staticmethod(np.arctan2)
    sin = staticmethod(np.sin)
    cos = staticmethod(np.cos)
    hypot = staticmethod(hypot_exact)
    not_ = staticmethod(np.logical_not)

    @staticmethod
    def any(mask) -> bool:
        return bool(np.count_nonzero(mask))

    @staticmethod
    def full(n: int, value, dtype=None):
        return np.full(n, value, dtype=dtype)

    @staticmethod
    def of(values, dtype=None):
        return np.array(values, dtype=dtype)

    @staticmethod
    def each(mask) -> list[int]:
        return np.flatnonzero(mask).tolist()

    @staticmethod
    def distinct(a, mask) -> list:
        return np.unique(a[mask]).tolist()

    @staticmethod
    def take(table: np.ndarray, k):
        return table[k]

    @staticmethod
    def get(a, k: int):
        return a[k]

    @staticmethod
    def copy(a):
        return a.copy()

    @staticmethod
    def set(a, k: int, value):
        a[k] = value
        return a

    @staticmethod
    def beam(a):
        return np.asarray(a)[:, None]

    @staticmethod
    def row_min(a):
        return np.min(a, axis=-1, initial=np.inf)

    @staticmethod
    def row_max(a):
        return np.max(a, axis=-1, initial=-np.inf)


class One:
    """One robot: every row value is a Python number (or bool, or str)."""

    @staticmethod
    def where(c, a, b):
        return a if c else b

    minimum = staticmethod(min)
    maximum = staticmethod(max)

    @staticmethod
    def atan2(y: float, x: float) -> float:
        return float(np.arctan2(y, x))

    @staticmethod
    def sin(a: float) -> float:
        return float(np.sin(a))

    @staticmethod
    def cos(a: float) -> float:
        return float(np.cos(a))

    @staticmethod
    def hypot(dx: float, dy: float, near) -> float:
        return math.hypot(dx, dy)

    not_ = staticmethod(operator.not_)
    any = staticmethod(bool)

    @staticmethod
    def full(n: int, value, dtype=None):
        if n != 1:
            raise ValueError("rows of one robot")
        return value

    @staticmethod
    def of(values, dtype=None):
        if len(values) != 1:
            raise ValueError("rows of one robot")
        return values[0]

    @staticmethod
    def each(mask) -> list[int]:
        return [0] if mask else []

    @staticmethod
    def distinct(a, mask) -> list:
        return [a] if mask else []

    @staticmethod
    def take(table: np.ndarray, k):
        return table[k].item()

    @staticmethod
    def get(a, k: int):
        return a

    @staticmethod
    def copy(a):
        return a

    @staticmethod
    def set(a, k: int, value):
        return value

    @staticmethod
    def beam(a):
        return a

    @staticmethod
    def row_min(a) -> float:
        return float(np.min(a, initial=np.inf))

    @staticmethod
    def row_max(a) -> float:
        return float(np.max(a, initial=-np.inf))


def by_occurrence(rows: np.ndarray) -> list[np.ndarray]:
    """Entry indices of ``rows`` in groups with no row twice: first occurrences, then second
    ones...: a batch that holds a robot twice is decided as that robot would hear it, in order."""
    if len(rows) < 2 or (rows[1:] > rows[:-1]).all() or len(np.unique(rows)) == len(rows):  # (ascending: the world's batches)
        return [np.arange(len(rows))]
    seen: dict[int, int] = {}
    nth = np.empty(len(rows), dtype=np.int64)
    for k, r in enumerate(rows.tolist()):
        nth[k] = seen[r] = seen.get(r, -1) + 1
    return [np.flatnonzero(nth == j) for j in range(int(nth.max()) + 1)]


def per_entry(n: int, rows: np.ndarray, columns: tuple[np.ndarray, ...], decide) -> list[np.ndarray]:
    """A rule over `MANY` rows applied to a batch's entries for ``rows`` (of ``n``; a row may
    repeat): each group of `by_occurrence` in turn becomes row values, a mask of the rows it holds
    and each of ``columns`` ``n`` wide, for ``decide(fresh, *columns)``; what it answers (a tuple
    of row values) is read back entry by entry, one array per answer."""
    fresh, full = np.zeros(n, dtype=bool), [np.zeros(n) for _ in columns]
    out: list[np.ndarray] = []
    for group in by_occurrence(rows):
        r = rows[group]
        fresh[:] = False
        fresh[r] = True
        for f, values in zip(full, columns):
            f[r] = values[group]
        answers = decide(fresh, *full)
        if not out:
            out = [np.zeros(len(rows), dtype=np.asarray(a).dtype) for a in answers]
        for o, a in zip(out, answers):
            o[group] = a[r]
    return out


Rows = Many | One
MANY, ONE = Many(), One()
