"""Means per group that do not depend on the other groups' rows: the same truck, the same bits, in any truck group.

pandas reduces the groups of a ``groupby(...).mean()`` with numpy's pairwise
``reduceat`` when the rows are sorted by group and hold no NaN, and with a
compensated running sum otherwise, so a truck's mean can differ in the last
bit depending on which other trucks share its table.  :func:`grouped_means`
sums every group in row order with :func:`numpy.bincount`,

    x̄_g = Σ_{k ∈ g} x_k / n_g   (k in row order, NaN values left out),

which involves only the group's own rows: reading a run in truck groups
(:func:`analysis.rundir.truck_groups`) then gives bit-identical per-truck results.
"""

from __future__ import annotations

import numpy as np
import pandas as pd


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
    grouper = values.groupby(by, observed=True, sort=True)
    ids = grouper.ngroup().to_numpy()
    n_groups = grouper.ngroups
    means = np.empty((n_groups, values.shape[1]))
    for j in range(values.shape[1]):
        x = values.iloc[:, j].to_numpy(dtype=float)
        present = ~np.isnan(x)
        count = np.bincount(ids[present], minlength=n_groups)
        total = np.bincount(ids[present], weights=x[present], minlength=n_groups)
        means[:, j] = np.where(count > 0, total / np.maximum(count, 1), np.nan)
    return pd.DataFrame(means, index=grouper.size().index, columns=values.columns)
