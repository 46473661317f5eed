"""Means per group that do not depend on the other groups' rows: the same truck, the same bits, in any truck group.

pandas reduces the groups of a ``groupby(...).mean()`` with numpy's pairwise
``reduceat`` when the rows are sorted by group and hold no NaN, and with a
compensated running sum otherwise, so a truck's mean can differ in the last
bit depending on which other trucks share its table.  :func:`grouped_means`
sums every group in row order with :func:`numpy.bincount`,

    x̄_g = Σ_{k ∈ g} x_k / n_g   (k in row order, NaN values left out),

which involves only the group's own rows: reading a run in truck groups
(:func:`analysis.rundir.truck_groups`) then gives bit-identical per-truck results.

The group of every row comes from :func:`group_ids` (the keys' codes, O(rows)),
not from ``GroupBy.ngroup``, which ranks the codes of categorical keys by sorting.
:class:`Groups` numbers the rows once and reduces any number of columns with
those numbers: counts, sums and means (:func:`numpy.bincount`, row order),
maxima, the last value in row order and pandas' linear quantile, each the
same bits as the pandas group-by it replaces (``groupby(by, observed=True,
sort=True)`` followed by ``count``, ``mean``, ``max``, ``last``, ``quantile``).
"""

from __future__ import annotations

import numpy as np
import pandas as pd


def _key_codes(key) -> tuple[np.ndarray, pd.Index]:
    """Codes of one grouping key into its sorted group values (a categorical's categories, in their order), −1 for
    NaN; the group values."""
    if isinstance(getattr(key, "dtype", None), pd.CategoricalDtype):
        categorical = key.array if isinstance(key, pd.Series) else key
        codes = np.asarray(categorical.codes, dtype=np.int64)
        return codes, pd.CategoricalIndex(pd.Categorical.from_codes(np.arange(len(categorical.categories)),
                                                                    dtype=categorical.dtype))
    codes, uniques = pd.factorize(key if isinstance(key, pd.Series) else np.asarray(key), sort=True)
    return codes.astype(np.int64), pd.Index(uniques)


def _dense(codes: np.ndarray, size: int) -> tuple[np.ndarray, int]:
    """Codes in [−1, size) renumbered 0 … m − 1 over the values present, keeping their order (−1 stays); m."""
    valid = codes >= 0
    if not valid.any():
        return np.full(codes.size, -1, dtype=np.int64), 0
    if size <= 4 * codes.size + 1024:
        present = np.bincount(codes[valid], minlength=size) > 0
        rank = np.cumsum(present) - 1
        return np.where(valid, rank[np.maximum(codes, 0)], -1), int(present.sum())
    uniques, inverse = np.unique(codes[valid], return_inverse=True)
    dense = np.full(codes.size, -1, dtype=np.int64)
    dense[valid] = inverse.ravel()
    return dense, len(uniques)


def group_ids(by: list) -> tuple[np.ndarray, pd.Index]:
    """Per row, the number of its observed group in sorted order (as ``groupby(by, observed=True, sort=True)``
    numbers them), −1 where a key is NaN; and the groups' index (as that groupby's ``size().index``).

    Parameters
    ----------
    by : list
        Grouping keys of equal length: Series, arrays or pandas Categoricals.
    """
    keys = [_key_codes(key) for key in by]
    ids, n = _dense(keys[0][0], len(keys[0][1]))
    for codes, values in keys[1:]:
        ids, n = _dense(np.where((ids >= 0) & (codes >= 0), ids * len(values) + codes, -1), n * len(values))
    row_of_group = np.zeros(n, dtype=np.int64)
    row_of_group[ids[ids >= 0]] = np.flatnonzero(ids >= 0)
    names = [getattr(key, "name", None) for key in by]
    levels = [values[codes[row_of_group]] for codes, values in keys]
    if len(by) == 1:
        return ids, levels[0].rename(names[0])
    return ids, pd.MultiIndex.from_arrays(levels, names=names)


class Groups:
    """The groups of ``by`` (:func:`group_ids`), numbered once and reduced column by column.

    Every reduction takes per-row values (a DataFrame, or a 2-D array of rows ×
    columns; NaN values are left out, rows with a NaN key too) and returns one
    row per observed group in sorted order (:attr:`index`) and one column per
    value column.

    Parameters
    ----------
    by : list
        Grouping keys of equal length: Series, arrays or pandas Categoricals.

    Attributes
    ----------
    ids : ndarray of int64
        Per row, its group's number (−1: a NaN key).
    index : Index
        The groups, as ``groupby(by, observed=True, sort=True).size().index``.
    size : int
        The number of groups.
    """

    def __init__(self, by: list) -> None:
        self.ids, self.index = group_ids(by)
        self.size = len(self.index)
        self._sorted = None

    def rows_by_group(self) -> tuple[np.ndarray, np.ndarray]:
        """The rows with a group, stably sorted by group (row order within a group), and each group's first
        position in that order: group g's rows are ``rows[starts[g]:starts[g + 1]]``."""
        if self._sorted is None:
            rows = np.flatnonzero(self.ids >= 0)
            rows = rows[_stable_order(self.ids[rows])]
            starts = np.searchsorted(self.ids[rows], np.arange(self.size))
            self._sorted = rows, starts
        return self._sorted

    def _frame(self, values, table: np.ndarray) -> pd.DataFrame:
        columns = values.columns if isinstance(values, pd.DataFrame) else None
        return pd.DataFrame(table, index=self.index, columns=columns)

    def _valid_ids(self) -> tuple[np.ndarray, np.ndarray | None]:
        """The group numbers of the rows with a group, and the mask of those rows (None: every row has one)."""
        if self.ids.size and self.ids.min() < 0:
            keyed = self.ids >= 0
            return self.ids[keyed], keyed
        return self.ids, None

    def counts(self, values) -> pd.DataFrame:
        """n_g per column: the rows of the group with a value (int64), as ``count``."""
        x = _matrix(values)
        ids, keyed = self._valid_ids()
        table = np.empty((self.size, x.shape[1]), dtype=np.int64)
        for j in range(x.shape[1]):
            column = x[:, j] if keyed is None else x[keyed, j]
            table[:, j] = np.bincount(ids, weights=~np.isnan(column), minlength=self.size)
        return self._frame(values, table)

    def means(self, values) -> pd.DataFrame:
        """x̄_g = Σ_{k ∈ g} x_k / n_g per column, summed in row order (module docstring); NaN where n_g = 0.

        A NaN value adds 0 to its group's sum (x + 0 = x exactly; the sum starts at +0) and 0 to its count.
        """
        x = _matrix(values)
        ids, keyed = self._valid_ids()
        table = np.empty((self.size, x.shape[1]))
        for j in range(x.shape[1]):
            column = x[:, j] if keyed is None else x[keyed, j]
            missing = np.isnan(column)
            count = np.bincount(ids, weights=~missing, minlength=self.size)
            total = np.bincount(ids, weights=np.where(missing, 0.0, column), minlength=self.size)
            table[:, j] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
        return self._frame(values, table)

    def maxima(self, values) -> pd.DataFrame:
        """max_{k ∈ g} x_k per column, as ``max``; NaN where n_g = 0."""
        return self._reduce_by_group(values, _group_maxima)

    def lasts(self, values) -> pd.DataFrame:
        """The value of the group's last row (in row order) that has one, per column, as ``last``; NaN where
        n_g = 0."""
        return self._reduce_by_group(values, _group_lasts)

    def _reduce_by_group(self, values, reduce) -> pd.DataFrame:
        """``reduce(column, starts)`` of every column, its rows in :meth:`rows_by_group` order and ``starts`` the
        first positions of the groups that have rows; NaN for the groups without rows."""
        x = _matrix(values)
        rows, starts = self.rows_by_group()
        table = np.full((self.size, x.shape[1]), np.nan)
        filled = np.diff(np.r_[starts, rows.size]) > 0
        if rows.size:
            for j in range(x.shape[1]):
                table[filled, j] = reduce(x[rows, j], starts[filled])
        return self._frame(values, table)

    def quantiles(self, values, q: float, order: np.ndarray | None = None) -> pd.DataFrame:
        """The q-quantile per group and column with pandas' linear interpolation, as ``quantile(q)``.

        Of the group's n values sorted, x₍₀₎ ≤ … ≤ x₍ₙ₋₁₎, with h = q·(n − 1),
        i = ⌊h⌋ and f = h mod 1: x₍ᵢ₎ when f = 0, else x₍ᵢ₎ + (x₍ᵢ₊₁₎ − x₍ᵢ₎)·f;
        NaN where n = 0.  ``order`` (rows × columns), each column's rows sorted
        by value (:func:`numpy.argsort`, NaN last), saves the sort when several
        groupings of the same values are reduced; the rows are then sorted
        stably by group.
        """
        x = _matrix(values)
        order = np.argsort(x, axis=0) if order is None else order
        table = np.full((self.size, x.shape[1]), np.nan)
        for j in range(x.shape[1]):
            rows = order[:, j]
            groups = self.ids[rows]
            rows, groups = rows[groups >= 0], groups[groups >= 0]
            by_group = _stable_order(groups)
            ordered, groups = x[rows[by_group], j], groups[by_group]
            starts = np.searchsorted(groups, np.arange(self.size))
            n = np.bincount(groups, weights=~np.isnan(ordered), minlength=self.size).astype(np.int64)
            filled = n > 0
            h = q * (n[filled] - 1).astype(float)
            i = h.astype(np.int64)
            f = h % 1
            low = ordered[starts[filled] + i]
            high = ordered[starts[filled] + np.where(f == 0.0, i, i + 1)]
            table[filled, j] = np.where(f == 0.0, low, low + (high - low) * f)
        return self._frame(values, table)


def _matrix(values) -> np.ndarray:
    """Per-row values as a 2-D float array (rows × columns)."""
    x = values.to_numpy(dtype=float) if isinstance(values, (pd.DataFrame, pd.Series)) else np.asarray(values, float)
    return x if x.ndim == 2 else x.reshape(len(x), 1)


def _group_maxima(column: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per group (rows ``column[starts[g]:starts[g + 1]]``), the largest non-NaN value; NaN where there is none."""
    present = ~np.isnan(column)
    largest = np.maximum.reduceat(np.where(present, column, -np.inf), starts)
    seen = np.maximum.reduceat(present, starts)
    return np.where(seen, largest, np.nan)


def _group_lasts(column: np.ndarray, starts: np.ndarray) -> np.ndarray:
    """Per group (rows ``column[starts[g]:starts[g + 1]]``), the last non-NaN value; NaN where there is none."""
    position = np.where(~np.isnan(column), np.arange(column.size), -1)
    last = np.maximum.reduceat(position, starts)
    return np.where(last >= 0, column[np.maximum(last, 0)], np.nan)


def _stable_order(codes: np.ndarray) -> np.ndarray:
    """The stable sort order of non-negative integer ``codes`` (a radix sort when they fit in 16 bits)."""
    if codes.size and codes.max() < np.iinfo(np.int16).max:
        codes = codes.astype(np.int16)
    return np.argsort(codes, kind="stable")


def grouped_means(values: pd.DataFrame, by) -> pd.DataFrame:
    """``values.groupby(by, observed=True, sort=True).mean()``, each group summed on its own in row order.

    Parameters
    ----------
    values : DataFrame
        Numeric columns (any column index, a MultiIndex too).
    by : list or Groups
        Grouping keys, as for :meth:`pandas.DataFrame.groupby` (columns of
        ``values`` are not looked up: pass arrays or Series), or their :class:`Groups`.

    Returns
    -------
    DataFrame
        One row per observed group, in sorted order, the columns of
        ``values``; NaN where a group has no non-NaN value.
    """
    return as_groups(by).means(values)


def as_groups(by) -> Groups:
    """``by`` if it is a :class:`Groups`, else the :class:`Groups` of the keys ``by``."""
    return by if isinstance(by, Groups) else Groups(by)
