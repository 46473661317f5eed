"""The paper's cases on this bench: the published values, the experiments, the figures to redraw.

Liu 2025 (World Electric Vehicle Journal 16(3):172, §5) tests its estimators on
a 6 t truck with 0 / 3000 / 5000 kg of load in TruckSim.  The bench's versions
of its cases are the experiment files ``runner/paper/experiments/paper_<case>_<sensors>.toml``
(cases :data:`PAPER_CASES`, sensor settings :data:`SENSOR_SETTINGS`);
:mod:`runner.paper.tables` tabulates their results against the published ones
and :mod:`runner.paper.run` runs them, draws the figures and writes the report.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path



#: Liu 2025, Table 3: mass RMSE (kg) under micro-acceleration, by load (kg).
PAPER_TABLE_3 = {
    0.0: {"ffrls": 269.72, "mffrls": 167.34},
    3000.0: {"ffrls": 222.12, "mffrls": 175.37},
    5000.0: {"ffrls": 259.16, "mffrls": 169.75},
}
#: Liu 2025, Table 4: mass RMSE (kg) under normal (standard) acceleration, by load (kg).
PAPER_TABLE_4 = {
    0.0: {"ffrls": 269.72, "mffrls": 159.28},
    3000.0: {"ffrls": 390.11, "mffrls": 311.78},
    5000.0: {"ffrls": 406.57, "mffrls": 345.67},
}
#: Liu 2025, Table 5: slope RMSE on the complex coupled road, by load (kg).  The table
#: states no unit; the paper's nomenclature gives the slope β in degrees.  Its
#: "Dynamic Model" / "Kinematic Model" columns are the CKFs on those models.
PAPER_TABLE_5 = {
    0.0: {"ckf_dynamic": 0.331, "ckf_kinematic": 2.547, "imm_ckf": 0.328},
    3000.0: {"ckf_dynamic": 0.348, "ckf_kinematic": 2.387, "imm_ckf": 0.331},
    5000.0: {"ckf_dynamic": 0.309, "ckf_kinematic": 2.648, "imm_ckf": 0.301},
}

#: Sensor settings each case runs with: "paper-like" (near-perfect, as the paper's TruckSim
#: HIL) and "realistic" (the bench defaults); both carry the paper's injected faults.
SENSOR_SETTINGS = ("paperlike", "realistic")

_MASS = ("ffrls", "mffrls", "mffrls_offset", "rls_mf")
_SLOPE = ("ckf_dynamic", "ckf_kinematic", "imm_ckf", "ekf_dynamic", "ekf_kinematic",
          "ckf_dynamic_tuned", "ckf_kinematic_tuned", "imm_ckf_tuned", "ekf_dynamic_tuned", "ekf_kinematic_tuned")
_MASS_RATIOS = (("mffrls", "ffrls"),)
_SLOPE_RATIOS = (("imm_ckf", "ckf_dynamic"), ("imm_ckf", "ckf_kinematic"),
                 ("imm_ckf_tuned", "ckf_dynamic_tuned"), ("imm_ckf_tuned", "ckf_kinematic_tuned"))


@dataclass(frozen=True)
class PaperCase:
    """One of the paper's test conditions and the table it is compared with.

    Attributes
    ----------
    case : str
        Experiment files ``paper_<case>_<sensors>.toml``.
    table : str
        The paper's table (or section) it is compared with, the ``table`` value of ``paper_tables.csv``.
    title : str
        The paper's table (or section) and condition.
    quantity : {"mass", "slope"}
    unit : str
    estimators : tuple of str
        Variants shown, in order.
    ratios : tuple of (str, str)
        RMSE ratios A/B shown.
    paper : dict or None
        Published RMSE by load and variant (None: the paper gives no table).
    """

    case: str
    table: str
    title: str
    quantity: str
    unit: str
    estimators: tuple[str, ...]
    ratios: tuple[tuple[str, str], ...]
    paper: dict[float, dict[str, float]] | None


#: The paper's cases on this bench.
PAPER_CASES = (
    PaperCase("mass_micro", "Table 3", "Table 3: mass RMSE, micro-acceleration (no shift)", "mass", "kg",
              _MASS, _MASS_RATIOS, PAPER_TABLE_3),
    PaperCase("mass_normal", "Table 4", "Table 4: mass RMSE, normal acceleration and deceleration (shifts)",
              "mass", "kg", _MASS, _MASS_RATIOS, PAPER_TABLE_4),
    PaperCase("slope_straight", "Sec. 5.2.2", "Sec. 5.2.2: slope RMSE, straight longitudinal grades (no table)",
              "slope", "deg", _SLOPE, _SLOPE_RATIOS, None),
    PaperCase("slope_coupled", "Table 5", "Table 5: slope RMSE, complex coupled road (Fig. 14)", "slope", "deg",
              _SLOPE, _SLOPE_RATIOS, PAPER_TABLE_5),
)

#: Columns of ``paper_tables.csv`` (the issue's contract), in this order, then :data:`EXTRA_COLUMNS`.
LONG_COLUMNS = ("table", "load_kg", "estimator", "rmse", "paper_rmse", "unit")
EXTRA_COLUMNS = ("sensors", "case", "truck_id", "run_id")
#: The sensor setting the figures are drawn from (the paper's near-perfect TruckSim signals).
FIGURE_SENSORS = "paperlike"


@dataclass(frozen=True)
class PaperFigure:
    """The bench's counterpart of one of the paper's figures.

    Attributes
    ----------
    file : str
        PNG name under ``figures/``.
    number : int or None
        The paper's figure number (None: a bench figure without counterpart).
    caption : str
        The paper's caption (or what the figure shows).
    case : str
        The :class:`PaperCase` whose :data:`FIGURE_SENSORS` run it is drawn from.
    load_kg : float
        The truck drawn.
    kind : {"mass", "slope", "modes"}
        :func:`runner.paper.figures.mass_figure`, ``slope_figure`` or ``mode_figure``.
    panels : tuple of (str, tuple of str)
        (heading, variants) per panel (mass and modes: one panel; its heading is unused).
    differs : str
        What the bench's figure does differently from the paper's.
    """

    file: str
    number: int | None
    caption: str
    case: str
    load_kg: float
    kind: str
    panels: tuple[tuple[str, tuple[str, ...]], ...]
    differs: str


_PAPER_PARAMETERS = "the paper's parameters"
_TUNED = "tuned for 10 Hz (preset \"tuned\", estimators/presets.py)"
_TURNING_ROAD = ("The paper draws Figs. 10-13 on a road of continuous turning up- and downhill; the bench has no "
                 "such road of its own and draws them from the coupled road (its turns are the unshaded "
                 "stretches). The bottom panel is the wheel angle (the paper's Fig. {angle}). ")
_MASS_FIGURE = ("The bench marks the outliers it injected (dotted red), the gear shifts (grey) and the scoring "
                "warm-up (blue); its estimators start from a 20 t prior, so the first seconds are off the axis. ")
_MICRO_FIGURE = _MASS_FIGURE + ("In the paper FFRLS jumps at ≈ 28 s and converges back within seconds, and hardly "
                                "moves at ≈ 57 s; on the bench it jumps at both outliers and recovers only at the "
                                "pace of λ = 0.9995 at 10 Hz (the Table 3 section measures it).")
_NORMAL_FIGURE = _MASS_FIGURE + ("The paper's estimates hold still through its shifts at ≈ 28, 38 and 57 s; the "
                                 "bench gates shifting samples out, so its estimates are flat there too, and both "
                                 "sit above the true mass by the unmodelled rotating mass (the Table 4 section).")

#: The paper's figures with estimates over time and the bench's counterparts.
PAPER_FIGURES = (
    PaperFigure("fig06_mass_micro_0kg.png", 6, "Mass estimation data for an unloaded vehicle under "
                "micro-acceleration conditions.", "mass_micro", 0.0, "mass", (("", ("ffrls", "mffrls")),),
                _MICRO_FIGURE),
    PaperFigure("fig07_mass_micro_5000kg.png", 7, "Mass estimation data for a loaded vehicle under "
                "micro-acceleration conditions.", "mass_micro", 5000.0, "mass", (("", ("ffrls", "mffrls")),),
                _MICRO_FIGURE),
    PaperFigure("fig08_mass_normal_0kg.png", 8, "Mass estimation results for the unloaded vehicle under normal "
                "acceleration and deceleration conditions.", "mass_normal", 0.0, "mass",
                (("", ("ffrls", "mffrls")),), _NORMAL_FIGURE),
    PaperFigure("fig09_mass_normal_5000kg.png", 9, "Mass estimation results for the loaded vehicle under normal "
                "acceleration and deceleration conditions.", "mass_normal", 5000.0, "mass",
                (("", ("ffrls", "mffrls")),), _NORMAL_FIGURE),
    PaperFigure("fig11_slope_turning_0kg.png", 11, "Results of slope estimation under no load conditions.",
                "slope_coupled", 0.0, "slope",
                ((_PAPER_PARAMETERS, ("ckf_kinematic", "ckf_dynamic", "ekf_kinematic", "ekf_dynamic")),
                 (_TUNED, ("ckf_kinematic_tuned", "ckf_dynamic_tuned", "ekf_kinematic_tuned", "ekf_dynamic_tuned"))),
                _TURNING_ROAD.format(angle=10) + "The lower slope panel adds the same filters tuned for 10 Hz."),
    PaperFigure("fig13_slope_turning_5000kg.png", 13, "Results of slope estimation under load conditions.",
                "slope_coupled", 5000.0, "slope",
                ((_PAPER_PARAMETERS, ("ckf_kinematic", "ckf_dynamic", "ekf_kinematic", "ekf_dynamic")),
                 (_TUNED, ("ckf_kinematic_tuned", "ckf_dynamic_tuned", "ekf_kinematic_tuned", "ekf_dynamic_tuned"))),
                _TURNING_ROAD.format(angle=12) + "The lower slope panel adds the same filters tuned for 10 Hz."),
    PaperFigure("fig15_slope_coupled_0kg.png", 15, "Results of slope estimation.", "slope_coupled", 0.0, "slope",
                ((_PAPER_PARAMETERS, ("ckf_kinematic", "ckf_dynamic", "imm_ckf")),
                 (_TUNED, ("ckf_kinematic_tuned", "ckf_dynamic_tuned", "imm_ckf_tuned"))),
                "The paper's straight stretches are at 25-30, 50-54, 76-80 and 100-106 s of its road; the bench's "
                "coupled road has its own (shaded green: the straight label of `massgrade conditions`). In the paper "
                "the kinematic CKF is the better one on its straights and far worse in its turns; on the bench the "
                "three filters lie close together everywhere (the Table 5 section). The paper does not state the "
                "load of Fig. 15; the bench shows the unloaded truck. The bottom panel is the wheel angle (the paper's "
                "Fig. 14)."),
    PaperFigure("fig16_mode_probabilities_0kg.png", 16, "Model probability calculated by the IMM algorithm.",
                "slope_coupled", 0.0, "modes", (("", ("imm_ckf", "imm_ckf_tuned")),),
                "Shown for the IMM with the paper's parameters and for the tuned one; the straight stretches "
                "(where the paper's kinematic model wins) are shaded green, braking grey (the dynamic model has no "
                "traction input then and μ drifts to the Markov chain's stationary value). In the paper μ switches "
                "with the road; on the bench it does not (the Table 5 section)."),
    PaperFigure("figS1_slope_straight_0kg.png", None, "Slope estimation on the straight grades (the bench's "
                "straight-grade case).",
                "slope_straight", 0.0, "slope",
                ((_PAPER_PARAMETERS, ("ckf_kinematic", "ckf_dynamic", "imm_ckf")),
                 (_TUNED, ("ckf_kinematic_tuned", "ckf_dynamic_tuned", "imm_ckf_tuned"))),
                "The straight 4 %, −3 %, 5 %, −2 % grades of runner/experiments/roads_paper.toml, where the "
                "kinematic model has no turn error."),
)


def experiment_name(case: str, sensors: str) -> str:
    """Name (and file stem) of the experiment of ``case`` with ``sensors``."""
    return f"paper_{case}_{sensors}"


def select_cases(names: list[str] | None = None) -> tuple[PaperCase, ...]:
    """The cases named (all of :data:`PAPER_CASES` for None), in table order.

    Raises
    ------
    ValueError
        A name that is no case.
    """
    known = {c.case: c for c in PAPER_CASES}
    for name in names or ():
        if name not in known:
            raise ValueError(f"unknown paper case {name!r} (known: {', '.join(known)})")
    return tuple(c for c in PAPER_CASES if names is None or c.case in names)


def experiment_paths(cases: tuple[PaperCase, ...] = PAPER_CASES) -> list[Path]:
    """The experiment files of the cases with every sensor setting, in table order."""
    folder = resources.files("runner.paper.experiments")
    return [Path(str(folder.joinpath(f"{experiment_name(c.case, s)}.toml"))) for c in cases for s in SENSOR_SETTINGS]

