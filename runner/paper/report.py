"""``paper_report.md``: the bench's replication of Liu 2025 against the paper, with measured reasons.

For every case (:class:`runner.paper.cases.PaperCase`) the report gives the
bench's RMSE beside the paper's, per load, for the paper-like and the
realistic sensors, with the relative difference

.. math::

    \\Delta = 100\\,(\\mathrm{RMSE}_{bench} / \\mathrm{RMSE}_{paper} - 1)\\ \\% ,

then the differences that matter -- |Δ| > :data:`DIFFERENCE_PCT` with the
paper-like sensors, or a best estimator other than the paper's at a load --
and the measurements that explain them (:mod:`runner.paper.diagnostics`).
Then each figure (:data:`runner.paper.cases.PAPER_FIGURES`) with the paper's
caption, what the bench's version does differently, and the PNG.

The report is text assembled from tables; it reads no files itself.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd

from runner.paper.figures import label
from estimators.slope import PAPER_MEASUREMENT_NOISE

#: A bench RMSE this far (percent) from the paper's counts as a difference.
DIFFERENCE_PCT = 25.0
#: Sensor setting the comparison with the paper is made on.
PAPER_SENSORS = "paperlike"
#: The paper's R₂: declared variance of the differentiated wheel speed, m²/s⁴.
PAPER_SPEED_RATE_VARIANCE = PAPER_MEASUREMENT_NOISE[1]


def _value(x: float, unit: str) -> str:
    if not np.isfinite(x):
        return "—"
    return f"{x:.0f}" if unit == "kg" else f"{x:.3f}"


def _span(values: Iterable[float], unit: str = "", digits: int | None = None) -> str:
    """``a–b`` (or ``a``) of the finite values, in the unit's format or with ``digits`` decimals."""
    finite = [v for v in values if np.isfinite(v)]
    if not finite:
        return "—"
    low, high = min(finite), max(finite)
    text = (lambda v: f"{v:.{digits}f}") if digits is not None else (lambda v: _value(v, unit))
    return text(low) if text(low) == text(high) else f"{text(low)}–{text(high)}"


def _pct(values: Iterable[float]) -> str:
    return _span([100.0 * v for v in values], digits=0) + " %"


def _delta(ours: float, paper: float) -> float:
    return 100.0 * (ours / paper - 1.0) if np.isfinite(paper) and paper > 0 else np.nan


def shown_estimators(frame: pd.DataFrame) -> list[str]:
    """The estimators a case's report table shows: the paper's, then their ``_tuned`` twins, in frame order.

    A case without published values shows the paper's slope filters (CKF
    kinematic, dynamic, IMM) and their tuned twins when it has them, else all.
    """
    names = list(dict.fromkeys(frame["estimator"]))
    published = [e for e in names if frame.loc[frame["estimator"] == e, "paper_rmse"].notna().any()]
    if not published:
        published = [e for e in ("ckf_kinematic", "ckf_dynamic", "imm_ckf") if e in names] or names
    return published + [f"{e}_tuned" for e in published if f"{e}_tuned" in names]


def comparison_table(frame: pd.DataFrame) -> str:
    """Markdown table of one case: per load and shown estimator the paper's RMSE and the bench's, with Δ."""
    unit = frame["unit"].iloc[0]
    sensors = list(dict.fromkeys(frame["sensors"]))
    header = ["load (kg)", "estimator", f"paper ({unit})"]
    for s in sensors:
        header += [f"bench, {s} ({unit})", "Δ vs paper"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    values = frame.set_index(["sensors", "load_kg", "estimator"])
    for load in sorted(frame["load_kg"].unique()):
        for estimator in shown_estimators(frame):
            paper = values.loc[(sensors[0], load, estimator), "paper_rmse"]
            cells = [f"{load:.0f}", label(estimator), _value(paper, unit)]
            for s in sensors:
                ours = values.loc[(s, load, estimator), "rmse"]
                delta = _delta(ours, paper)
                cells += [_value(ours, unit), f"{delta:+.0f} %" if np.isfinite(delta) else ""]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def differences(frame: pd.DataFrame) -> list[str]:
    """Sentences on where the bench (paper-like sensors) differs from the paper: |Δ| > 25 % and the ranking."""
    rows = frame[(frame["sensors"] == PAPER_SENSORS) & frame["paper_rmse"].notna()]
    if rows.empty:
        return ["The paper gives no table for this case; the bench's numbers stand alone."]
    unit = rows["unit"].iloc[0]
    found = []
    for estimator, g in rows.groupby("estimator", sort=False):
        deltas = [_delta(o, p) for o, p in zip(g["rmse"], g["paper_rmse"])]
        far = [f"{load:.0f} kg: {_value(o, unit)} against {_value(p, unit)} {unit} ({d:+.0f} %)"
               for load, o, p, d in zip(g["load_kg"], g["rmse"], g["paper_rmse"], deltas) if abs(d) > DIFFERENCE_PCT]
        if far:
            found.append(f"{label(estimator)} differs by more than {DIFFERENCE_PCT:.0f} % at " + "; ".join(far) + ".")
        else:
            found.append(f"{label(estimator)} is within {DIFFERENCE_PCT:.0f} % of the paper at every load "
                         f"({', '.join(f'{d:+.0f} %' for d in deltas)}).")
    for load, g in rows.groupby("load_kg"):
        paper_best, ours_best = g.loc[g["paper_rmse"].idxmin(), "estimator"], g.loc[g["rmse"].idxmin(), "estimator"]
        if paper_best != ours_best:
            found.append(f"Ranking reversed at {load:.0f} kg: the paper's best is {label(paper_best)}, the bench's "
                         f"{label(ours_best)} ({_value(g['rmse'].min(), unit)} {unit}).")
    return found


def _mass_reasons(case: str, paperlike: pd.DataFrame, realistic: pd.DataFrame) -> list[str]:
    """Measured reasons for a mass case (diagnostics of :func:`runner.paper.diagnostics.mass_diagnostics`)."""
    p, r = paperlike, realistic
    reasons = [
        f"**Unmodelled rotating mass.** Before the first outlier (after the warm-up) FFRLS is biased by "
        f"{_span(p['ffrls.bias_before_outlier_kg'], 'kg')} kg and MFFRLS by "
        f"{_span(p['mffrls.bias_before_outlier_kg'], 'kg')} kg with paper-like sensors. The plant accelerates "
        f"its wheels, engine and gearbox too (m + m_rot(i_g), the rotating mass reflected through the engaged "
        f"gear), which the paper's regression y = m φ does not model; over the samples MFFRLS used that alone "
        f"predicts Δm_rot = Σ m_rot v̇φ / Σ φ² = {_span(p['inertia_bias_kg'], 'kg')} kg (loads "
        f"{', '.join(f'{x:.0f}' for x in p['load_kg'])} kg), growing with the mass.",
    ]
    if case == "mass_micro":
        reasons += [
            f"**FFRLS keeps the outlier.** FFRLS's RMSE is {_span(p['ffrls.rmse_before_outlier_kg'], 'kg')} kg "
            f"before the outlier at 28 s and {_span(p['ffrls.rmse_from_outlier_kg'], 'kg')} kg from it on. With "
            f"λ = 0.9995 at the bench's 10 Hz it remembers 1/(1 − λ) = 2000 samples (200 s), longer than the "
            f"run; the paper's FFRLS recovers within seconds in its Fig. 6, which at the same λ needs a much "
            f"higher sampling rate or a smaller outlier (the paper states neither). MFFRLS gives the outlier "
            f"samples a Huber weight ψ of at most {_span(p['outlier_max_weight'], digits=3)} and stays at "
            f"{_span(p['mffrls.rmse_from_outlier_kg'], 'kg')} kg RMSE from the outlier on, which is why the "
            f"bench's MFFRLS/FFRLS ratio is far below the paper's.",
        ]
    else:
        reasons += [
            f"**MFFRLS converges later.** MFFRLS first comes within 5 % of the true mass at "
            f"t' = {_span(p['mffrls.first_within_5pct_s'], digits=1)} s, FFRLS at "
            f"{_span(p['ffrls.first_within_5pct_s'], digits=1)} s: ψ = min(1, c/|r|) caps each correction "
            f"from the 20 t prior at c = 200 N, so MFFRLS's first scored seconds (warm-up 10 s) still carry the "
            f"prior (RMSE before the outlier: MFFRLS {_span(p['mffrls.rmse_before_outlier_kg'], 'kg')} kg, FFRLS "
            f"{_span(p['ffrls.rmse_before_outlier_kg'], 'kg')} kg). Samples while shifting or braking, or with "
            f"|φ| < 0.1 m/s² (cruising), are gated out (MFFRLS uses {_pct(p['used_share'])} of its present "
            f"samples), so the shifts themselves do not disturb either estimator here, unlike in the paper.",
        ]
    reasons += [
        f"**How much the fixed c = 200 N down-weights.** With paper-like sensors MFFRLS gives ψ < 1 to "
        f"{_pct(p['downweighted_share'])} of the samples it uses (mean ψ {_span(p['mean_weight'], digits=2)}); "
        f"with realistic sensors to {_pct(r['downweighted_share'])} (mean ψ {_span(r['mean_weight'], digits=2)}). "
        + ("So the rejection of ordinary residuals matters with realistic sensors, not with paper-like ones."
           if p["downweighted_share"].max() < 0.2 <= r["downweighted_share"].max() else ""),
        f"**Realistic sensors.** The accelerometer offsets b = "
        f"{', '.join(f'{b:+.3f}' for b in r['accel_offset_mps2'])} m/s² bias a φ-based mass by about "
        f"−m b / φ̄ = {', '.join(f'{x:+.0f}' for x in r['offset_bias_kg'])} kg (measured MFFRLS bias before "
        f"the outlier: {', '.join(f'{x:+.0f}' for x in r['mffrls.bias_before_outlier_kg'])} kg), and the "
        f"excitation gate |φ| ≥ 0.1 m/s² leaves MFFRLS {_pct(r['used_share'])} of the samples. TruckSim's "
        f"signals in the paper carry no such offset.",
    ]
    return reasons


def _condition(table: pd.DataFrame, family: str, prefix: str) -> pd.Series:
    rows = table[(table["condition"] == family) & table["bin"].str.startswith(prefix)]
    return rows.iloc[0] if len(rows) else pd.Series(dtype=float)


def _slope_reasons(case_frame: pd.DataFrame, paperlike: pd.DataFrame) -> list[str]:
    """Measured reasons for a slope case (diagnostics of :func:`runner.paper.diagnostics.slope_diagnostics`)."""
    bench = case_frame[case_frame["sensors"] == PAPER_SENSORS].set_index(["estimator", "load_kg"])["rmse"]
    realistic = case_frame[case_frame["sensors"] != PAPER_SENSORS].set_index(["estimator", "load_kg"])["rmse"]
    paper_filters = ["ckf_kinematic", "ckf_dynamic", "imm_ckf"]
    tuned = [f"{e}_tuned" for e in paper_filters]
    straight, turning = _condition(paperlike, "motion", "straight"), _condition(paperlike, "motion", "turning")
    braking = _condition(paperlike, "braking", "braking")
    total = paperlike.loc[paperlike["condition"] == "braking", "n_samples"].sum()
    column = "{}.slope_rmse_deg".format
    clean = _condition(paperlike, "faults", "clean")
    reasons = [
        f"**The paper's R at 10 Hz.** With the paper's parameters the CKFs and the IMM reach "
        f"{_span(bench.loc[paper_filters], digits=2)}° with paper-like sensors. Their second measurement, the "
        f"differentiated wheel speed, carries an error of variance {clean['speed_rate_noise_var_m2ps4']:.3g} "
        f"m²/s⁴ on the bench at 10 Hz (measured against the differentiated true speed, fault-free samples), "
        f"{clean['speed_rate_noise_var_m2ps4'] / PAPER_SPEED_RATE_VARIANCE:.0f} times the paper's "
        f"R₂ = {PAPER_SPEED_RATE_VARIANCE:g}: the filters trust it too much and carry its noise into β "
        f"(the paper does not state its sampling rate; the variance grows as 1/Δt²). With Q and R for 10 Hz "
        f"(preset \"tuned\", estimators/presets.py) they reach {_span(bench.loc[tuned], digits=2)}° (realistic sensors: "
        f"{_span(realistic.loc[tuned], digits=2)}°), the paper's level (0.30–0.35° for dynamic and IMM).",
    ]
    if len(turning) and len(straight):
        ratio = turning[column("ckf_kinematic")] / turning[column("ckf_dynamic")]
        published = case_frame[case_frame["sensors"] == PAPER_SENSORS].set_index(["estimator", "load_kg"])["paper_rmse"]
        paper_ratio = (published.loc["ckf_kinematic"] / published.loc["ckf_dynamic"]).to_numpy()
        reasons.append(
            f"**The kinematic model's turn error is small on the bench's road.** The error term of the kinematic "
            f"model, atan(v_y r_z / g), has an RMS of {turning['kinematic_error_rms_deg']:.3f}° in the turns "
            f"({turning['bin']}, {turning['n_samples']:.0f} samples) and {straight['kinematic_error_rms_deg']:.3f}° "
            f"on the straights ({straight['bin']}); CKF kinematic's RMSE is "
            f"{turning[column('ckf_kinematic')]:.3f}° in the turns against "
            f"{turning[column('ckf_dynamic')]:.3f}° for CKF dynamic (×{ratio:.2f}), and on the straights "
            f"{straight[column('ckf_kinematic')]:.3f}° against {straight[column('ckf_dynamic')]:.3f}°. "
            + (f"The paper's kinematic CKF is {_span(paper_ratio, digits=1)} times worse than its dynamic one "
               f"({_span(published.loc['ckf_kinematic'], digits=2)}°); a turn error of that size is "
               f"{_span(published.loc['ckf_kinematic'] / turning['kinematic_error_rms_deg'], digits=0)} times the "
               f"bench's, i.e. tighter or faster turns (the paper gives neither the radius nor the speed of its "
               f"road)." if np.isfinite(paper_ratio).any() else ""))
        reasons.append(
            f"**The IMM's mode probabilities do not follow the road.** Mean μ_kinematic of IMM-CKF on straights "
            f"{straight['imm_ckf.p_kinematic_mean']:.2f}, in turns {turning['imm_ckf.p_kinematic_mean']:.2f} "
            f"(tuned: {straight['imm_ckf_tuned.p_kinematic_mean']:.2f} / "
            f"{turning['imm_ckf_tuned.p_kinematic_mean']:.2f}); the paper's Fig. 16 has the kinematic model far "
            f"ahead on straights. Both models predict the same z = [v_w, v̇_w], and each model's β random walk "
            f"absorbs its model error within seconds, so the innovations carry no mode evidence "
            f"(docs/findings/imm_modes.md gives the measured grid). While braking "
            f"({braking['n_samples'] / total:.0%} of the samples, downhill) the dynamic model has no traction "
            f"input and is not updated, and μ relaxes toward the Markov chain's stationary value (1/3 kinematic "
            f"for the paper's transition matrix): the flat stretches of Fig. 16.")
    faults = _condition(paperlike, "faults", "fault")
    if len(faults) and len(clean):
        reasons.append(
            f"**Outliers and noise bursts.** In the fault windows ({faults['n_samples']:.0f} samples) the "
            f"RMSE of CKF kinematic / CKF dynamic / IMM-CKF is "
            f"{' / '.join(f'{faults[column(e)]:.2f}' for e in paper_filters)}° against "
            f"{' / '.join(f'{clean[column(e)]:.2f}' for e in paper_filters)}° outside them (tuned: "
            f"{' / '.join(f'{faults[column(e)]:.2f}' for e in tuned)}° against "
            f"{' / '.join(f'{clean[column(e)]:.2f}' for e in tuned)}°).")
    imm = [bench.loc[("imm_ckf", load)] / min(bench.loc[("ckf_kinematic", load)], bench.loc[("ckf_dynamic", load)])
           for load in sorted(case_frame["load_kg"].unique())]
    reasons.append(f"**IMM against the better single CKF** (paper: about 3 % better): IMM-CKF / best CKF = "
                   f"{', '.join(f'{x:.3f}' for x in imm)} by load with the paper's parameters.")
    return reasons


def figure_section(figures: list, folder: str) -> list[str]:
    """One subsection per :class:`runner.paper.cases.PaperFigure`: caption, what differs, the PNG (relative link)."""
    lines = ["## Figures", "",
             "Drawn from the paper-like runs; x = time since the truck departed (the faults are timed from it)."]
    for figure in figures:
        name = f"Fig. {figure.number}" if figure.number is not None else "Bench figure"
        lines += ["", f"### {name}: {figure.caption}", "", figure.differs, "",
                  f"![{name}]({folder}/{figure.file})"]
    return lines


def report_markdown(frame: pd.DataFrame, cases: tuple, diagnostics: dict[tuple[str, str], pd.DataFrame],
                    figures: list, figure_folder: str) -> str:
    """The whole report.

    Parameters
    ----------
    frame : DataFrame
        :func:`runner.paper.cases.long_table` of the cases.
    cases : tuple of PaperCase
    diagnostics : dict
        {(case, sensors): diagnostics table of that run}.
    figures : list of PaperFigure
        The figures drawn, in order.
    figure_folder : str
        Folder of the PNGs relative to the report.
    """
    lines = ["# Liu 2025 (WEVJ 16(3):172) replicated on the massgrade bench", "",
             "Each case runs the paper's 6 t truck with 0 / 3000 / 5000 kg, one truck per load, with the paper's "
             "outliers at 28 s and 57 s (and, for slope, its noise bursts at 32–37 s and 90–95 s), twice: with "
             "**paper-like** sensors (small white noise only, as TruckSim hands them over) and with the bench's "
             "**realistic** ones (CAN torque gain error, tyre scale error, accelerometer offset and chassis "
             "pitch). The paper-like run is the paper's condition. RMSE per truck after a 10 s warm-up; "
             f"Δ = bench / paper − 1; differences are named beyond {DIFFERENCE_PCT:.0f} % or where the best "
             "estimator differs. All numbers: `paper_tables.csv`.", ""]
    for case in cases:
        case_frame = frame[frame["case"] == case.case]
        lines += [f"## {case.title}", "", comparison_table(case_frame), "", "**Where the bench differs.**", ""]
        lines += [f"* {s}" for s in differences(case_frame)]
        lines += ["", "**Why (measured on the bench's runs).**", ""]
        paperlike = diagnostics[(case.case, PAPER_SENSORS)]
        if case.quantity == "mass":
            other = next(v for (c, s), v in diagnostics.items() if c == case.case and s != PAPER_SENSORS)
            reasons = _mass_reasons(case.case, paperlike, other)
        else:
            reasons = _slope_reasons(case_frame, paperlike)
        lines += [f"* {s}" for s in reasons] + [""]
    lines += figure_section(figures, figure_folder)
    return "\n".join(lines) + "\n"
