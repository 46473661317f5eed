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


def grouped_means(values: pd.DataFrame, by: list) -> pd.DataFrame:
    """``values.groupby(by, observed=True, sort=True).mean()``, each group summed on its own in row order.

    Parameters
    ----------
    values : DataFrame
        Numeric columns (any column index, a MultiIndex too).
    by : list
        Grouping keys, as for :meth:`pandas.DataFrame.groupby` (columns of
        ``values`` are not looked up: pass arrays or Series).

    Returns
    -------
    DataFrame
        One row per observed group, in sorted order, the columns of
        ``values``; NaN where a group has no non-NaN value.
    """
    ids, index = group_ids(by)
    n_groups = len(index)
    means = np.empty((n_groups, values.shape[1]))
    for j in range(values.shape[1]):
        x = values.iloc[:, j].to_numpy(dtype=float)
        present = ~np.isnan(x) & (ids >= 0)
        count = np.bincount(ids[present], minlength=n_groups)
        total = np.bincount(ids[present], weights=x[present], minlength=n_groups)
        means[:, j] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return pd.DataFrame(means, index=index, columns=values.columns)
