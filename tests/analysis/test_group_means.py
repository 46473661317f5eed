"""grouped_means, group_ids and Groups: pandas' groups, in pandas' order, each group summed on its own; every other
reduction the same bits as pandas' group-by."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.metrics.group_means import Groups, group_ids, grouped_means


def _keys(n: int, seed: int) -> dict[str, object]:
    rng = np.random.default_rng(seed)
    truck = pd.Series(pd.Categorical(rng.choice(list("edcba"), n), categories=list("zedcba")), name="truck_id")
    truck[rng.random(n) < 0.1] = np.nan
    return {
        "truck": truck,
        "codes": rng.integers(0, 7, n),
        "route": pd.Series(rng.choice(["x", "y", "w"], n), name="route"),
        "label": pd.Categorical(rng.choice(["lo", "hi"], n), categories=["lo", "mid", "hi"]),
    }


@pytest.mark.parametrize("names", [["truck"], ["codes"], ["route"], ["label"], ["truck", "codes"],
                                   ["route", "label"], ["truck", "label", "codes"]])
def test_group_ids_number_the_groups_as_pandas_does(names):
    checked = 0
    for seed in range(5):
        keys = _keys(500 + 37 * seed, seed)
        by = [keys[name] for name in names]
        grouped = pd.DataFrame({"v": np.zeros(len(by[0]))}).groupby(by, observed=True, sort=True)
        expected = grouped.ngroup().to_numpy(dtype=float, na_value=np.nan)
        ids, index = group_ids(by)
        np.testing.assert_array_equal(np.where(ids >= 0, ids, np.nan), expected)
        pd.testing.assert_index_equal(index, grouped.size().index, exact=True)
        checked += 1
    assert checked == 5


def test_grouped_means_equal_pandas_and_do_not_depend_on_the_other_groups():
    keys = _keys(2000, 7)
    rng = np.random.default_rng(1)
    values = pd.DataFrame({"a": rng.normal(size=2000), "b": np.where(rng.random(2000) < 0.2, np.nan, 1.0)})
    by = [keys["truck"], keys["label"]]
    means = grouped_means(values, by)
    expected = values.groupby(by, observed=True, sort=True).mean()
    pd.testing.assert_frame_equal(means, expected, check_exact=False, rtol=1e-12)
    alone = keys["truck"] == "a"
    part = grouped_means(values[alone.to_numpy()], [keys["truck"][alone], pd.Series(keys["label"])[alone.to_numpy()]])
    pd.testing.assert_frame_equal(part, means.loc[part.index], check_exact=True)


@pytest.mark.parametrize("seed", range(4))
def test_groups_reduce_every_column_as_pandas_does_to_the_bit(seed):
    rng = np.random.default_rng(seed)
    n = 1500 + 500 * seed
    keys = _keys(n, seed)
    by = [keys["truck"], keys["label"]]
    values = pd.DataFrame(np.abs(rng.normal(size=(n, 3))) * 10.0 ** rng.integers(-3, 3),
                          columns=pd.MultiIndex.from_tuples([("a", "slope"), ("b", "mass"), ("c", "slope")]))
    values.iloc[rng.random(n) < 0.3, 0] = np.nan
    values.iloc[:, 2] = np.round(values.iloc[:, 2], 1)  # ties
    if seed == 0:
        values.iloc[:, 1] = np.nan  # a column without values
    groups, grouped = Groups(by), values.groupby(by, observed=True, sort=True)
    order = np.argsort(values.to_numpy(), axis=0)
    for mine, theirs in ((groups.counts(values), grouped.count()), (groups.maxima(values), grouped.max()),
                         (groups.lasts(values), grouped.last()),
                         (groups.quantiles(values, 0.95), grouped.quantile(0.95)),
                         (groups.quantiles(values, 0.95, order), grouped.quantile(0.95)),
                         (groups.quantiles(values, 0.5), grouped.quantile(0.5))):
        pd.testing.assert_frame_equal(mine, theirs, check_exact=True)
    pd.testing.assert_frame_equal(groups.means(values), grouped_means(values, by), check_exact=True)


def test_groups_of_keys_that_are_all_missing_are_empty():
    groups = Groups([pd.Categorical.from_codes(np.full(5, -1), categories=["a", "b"])])
    assert groups.size == 0 and (groups.ids == -1).all()
    assert groups.quantiles(np.arange(5.0), 0.95).shape == (0, 1) and groups.counts(np.arange(5.0)).shape == (0, 1)
