"""The paper's tables from the bench's pooled summary, shaped like the paper's and as one long table.

:func:`paper_tables` turns the pooled summary of the paper's cases into one
table per case: rows (sensors, load), columns the bench's per-truck RMSE of each
estimator next to the paper's published value, then ratios of RMSEs,

.. math::

    \\rho_{A/B} = \\mathrm{RMSE}_A / \\mathrm{RMSE}_B ,

below 1 where A is better: MFFRLS/FFRLS (the paper's claim: MFFRLS better)
and IMM-CKF against each single-model CKF (the paper's claim: about 3 %
better than the better single filter).  Each truck of a run carries one load,
so a row's RMSE is that truck's ``rmse`` of :mod:`analysis.metrics.summary`: kg for
mass, degrees for slope, after the experiment's scoring warm-up.

:func:`long_table` is ``paper_tables.csv``: one row per (table, sensors, load,
estimator) with the columns :data:`~runner.paper.cases.LONG_COLUMNS`
(``table``, ``load_kg``, ``estimator``, ``rmse``, ``paper_rmse``, ``unit``)
first, then :data:`~runner.paper.cases.EXTRA_COLUMNS` (``sensors``, ``case``,
``truck_id``, ``run_id``).  Every case runs with both sensor settings, so a
(table, load, estimator) has two rows; the ``paperlike`` one is the paper's
condition.  ``paper_rmse`` is empty where the paper gives no number (the
bench's extra variants, the straight-grade case).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from runner.paper.cases import EXTRA_COLUMNS, LONG_COLUMNS, PAPER_CASES, SENSOR_SETTINGS, PaperCase, experiment_name


def _paper_value(case: PaperCase, load: float, estimator: str) -> float:
    return (case.paper or {}).get(load, {}).get(estimator, np.nan)


def case_rows(summary: pd.DataFrame, case: PaperCase) -> pd.DataFrame:
    """The summary rows of the case's runs, quantity and estimators, with a ``sensors`` column.

    A row's run is told by its ``run_id`` = ``<experiment name>-<hash>``.
    """
    names = {experiment_name(case.case, s): s for s in SENSOR_SETTINGS}
    summary = summary.reset_index(drop=True)
    experiment = summary["run_id"].str.rsplit("-", n=1).str[0]
    return summary[experiment.isin(names) & (summary["quantity"] == case.quantity)
                   & summary["estimator"].isin(case.estimators)].assign(sensors=experiment.map(names))


def case_table(summary: pd.DataFrame, case: PaperCase) -> pd.DataFrame:
    """One paper table from a pooled summary.

    Parameters
    ----------
    summary : DataFrame
        Summary rows (:mod:`analysis.metrics.summary` columns) of the case's runs,
        ``run_id`` = ``<experiment name>-<hash>``.
    case : PaperCase

    Returns
    -------
    DataFrame
        Index (sensors, load_kg); per estimator the bench's RMSE and, where
        the paper has it, ``"<estimator> (paper)"``; per ratio A/B the bench's
        RMSE_A / RMSE_B and ``"A/B (paper)"``.

    Raises
    ------
    ValueError
        A run holds two trucks with the same load (a row would be ambiguous).
    """
    rows = case_rows(summary, case)
    duplicated = rows.duplicated(["sensors", "load_kg", "estimator"])
    if duplicated.any():
        first = rows[duplicated].iloc[0]
        raise ValueError(f"case {case.case!r}: run {first['run_id']} has several trucks with load_kg = "
                         f"{float(first['load_kg'])!r}; the paper's tables need one truck per load")
    bench = rows.pivot(index=["sensors", "load_kg"], columns="estimator", values="rmse")
    order = [s for s in SENSOR_SETTINGS if s in bench.index.get_level_values("sensors")]
    bench = bench.reindex(pd.MultiIndex.from_product(
        [order, sorted(bench.index.get_level_values("load_kg").unique())], names=["sensors", "load_kg"]))
    loads = bench.index.get_level_values("load_kg")
    table = pd.DataFrame(index=bench.index)
    for estimator in case.estimators:
        table[estimator] = bench[estimator] if estimator in bench else np.nan
        if any(estimator in values for values in (case.paper or {}).values()):
            table[f"{estimator} (paper)"] = [_paper_value(case, load, estimator) for load in loads]
    for a, b in case.ratios:
        table[f"{a}/{b}"] = table[a] / table[b]
        if f"{a} (paper)" in table and f"{b} (paper)" in table:
            table[f"{a}/{b} (paper)"] = table[f"{a} (paper)"] / table[f"{b} (paper)"]
    return table


def paper_tables(summary: pd.DataFrame, cases: tuple[PaperCase, ...] = PAPER_CASES) -> dict[str, pd.DataFrame]:
    """The table of each case (:func:`case_table`), keyed by the case's title."""
    return {case.title: case_table(summary, case) for case in cases}


def _format(x: float) -> str:
    if not np.isfinite(x):
        return "—"
    return f"{x:.3f}" if abs(x) < 10 else f"{x:.0f}"


def tables_markdown(tables: dict[str, pd.DataFrame]) -> str:
    """The tables as Markdown, one section per paper table, the paper cited once."""
    lines = ["# Liu 2025 (WEVJ 16(3):172) on the massgrade bench", "",
             "RMSE per truck after the scoring warm-up; `(paper)` = the published value; "
             "`A/B` = RMSE_A / RMSE_B (< 1: A better).", ""]
    for title, table in tables.items():
        flat = table.reset_index()
        lines += [f"## {title}", "", "| " + " | ".join(flat.columns) + " |",
                  "|" + "---|" * len(flat.columns)]
        for _, row in flat.iterrows():
            cells = [row["sensors"], f"{row['load_kg']:.0f}"] + [_format(v) for v in row.iloc[2:]]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines)


def long_table(summary: pd.DataFrame, cases: tuple[PaperCase, ...] = PAPER_CASES) -> pd.DataFrame:
    """The bench's RMSE beside the paper's, one row per (table, sensors, load, estimator).

    Parameters
    ----------
    summary : DataFrame
        Summary rows of the cases' runs (as :func:`case_table`).
    cases : tuple of PaperCase

    Returns
    -------
    DataFrame
        Columns :data:`LONG_COLUMNS` then :data:`EXTRA_COLUMNS`; rows in
        table order, then sensors (:data:`SENSOR_SETTINGS`), load and the
        case's estimator order.  ``rmse`` is the truck's summary ``rmse``
        (NaN for an estimator the run lacks), ``paper_rmse`` the published
        value or NaN.

    Raises
    ------
    ValueError
        As :func:`case_table`.
    """
    parts = []
    for case in cases:
        table = case_table(summary, case)
        trucks = (case_rows(summary, case).drop_duplicates(["sensors", "load_kg"])
                  .set_index(["sensors", "load_kg"])[["truck_id", "run_id"]])
        for (sensors, load), row in table.iterrows():
            for estimator in case.estimators:
                parts.append({"table": case.table, "load_kg": load, "estimator": estimator,
                              "rmse": row[estimator], "paper_rmse": _paper_value(case, load, estimator),
                              "unit": case.unit, "sensors": sensors, "case": case.case,
                              "truck_id": trucks.loc[(sensors, load), "truck_id"],
                              "run_id": trucks.loc[(sensors, load), "run_id"]})
    return pd.DataFrame(parts, columns=list(LONG_COLUMNS + EXTRA_COLUMNS))

