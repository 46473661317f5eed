"""analysis.report.report on the shared tiny real run: every section, every figure link resolving (Markdown and HTML);
a directory without results and a run without scored samples; the pieces it is assembled from by hand."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.report.document import Document, format_number, format_p
from analysis.rundir import (
    CHECKPOINT_DIR, STEPS_DIR, SUMMARY_FILE, load_summary, read_experiment, write_experiment, write_summary,
)
from analysis.report.report import write_report
from analysis.report.timeseries import fault_spans, representative_trucks
from runner.cli.main import main
from runner.experiment.schema import parse_experiment
from runner.execute.run import run_experiment

SECTIONS = ("## Run", "## Fleet table", "## Variant comparison", "## Estimates over time", "## Driving conditions",
            "## Maps")


def _markdown_links(markdown: str) -> list[str]:
    return re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)


@pytest.fixture(scope="module")
def report_dir(tiny_run, tmp_path_factory) -> tuple[Path, list[Path]]:
    out = tmp_path_factory.mktemp("report")
    return out, write_report(tiny_run, out)


@pytest.mark.sumo
def test_report_has_every_section_and_the_run_facts(report_dir, tiny_run):
    out, written = report_dir
    assert [p.name for p in written[:2]] == ["report.md", "report.html"] and all(p.is_file() for p in written)
    markdown = (out / "report.md").read_text()
    positions = [markdown.index(section + "\n") for section in SECTIONS]
    assert positions == sorted(positions)
    run_id = load_summary(tiny_run)["run_id"].iloc[0]
    assert markdown.startswith(f"# massgrade report: {run_id}\n")
    assert "| trucks | 4 — by class:" in markdown and "| SUMO trouble | 0 collisions," in markdown
    for quantity in ("slope", "mass"):
        assert f"### {quantity}: RMSE per truck" in markdown
    assert "(median by slope RMSE of" in markdown
    # driving conditions: counts, then a mean over trucks with its CI per shown variant
    assert re.search(r"\n\| motion \| [^|]+ \| \d+ \| \d+ \| [\d.]+ \[[\d.]+, [\d.]+\] \|", markdown)


@pytest.mark.sumo
def test_every_figure_link_resolves_relative_to_the_report_also_after_copying(report_dir, tmp_path):
    out, written = report_dir
    copy = tmp_path / "copied"
    shutil.copytree(out, copy)
    markdown = (copy / "report.md").read_text()
    links = _markdown_links(markdown)
    assert {"comparison_slope_rmse.png", "comparison_mass_rmse.png"} <= set(links)
    assert sum(link.startswith("timeseries_") for link in links) in (1, 2)
    assert any(link.startswith("maps/") for link in links)
    assert "*coupled: slope error along the route" in markdown
    for link in links:
        assert not Path(link).is_absolute() and (copy / link).is_file(), link
    html = (copy / "report.html").read_text()
    assert re.findall(r'<img src="([^"]+)"', html) == links
    assert html.count("<table>") == markdown.count("\n|---")
    pngs = {p.relative_to(out).as_posix() for p in written if p.suffix == ".png"}
    assert set(links) <= pngs


@pytest.mark.sumo
def test_the_report_command_writes_into_the_run_and_a_directory_without_results_fails_clearly(tiny_run, tmp_path,
                                                                                              capsys):
    empty = tmp_path / "not_a_run"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match=rf"not_a_run/{SUMMARY_FILE}: not found \(.*holds no results"):
        write_report(empty)
    assert main(["report", str(empty)]) == 2
    assert f"{SUMMARY_FILE}: not found" in capsys.readouterr().err
    copy = tmp_path / "run"
    shutil.copytree(tiny_run, copy, ignore=shutil.ignore_patterns(CHECKPOINT_DIR))
    assert main(["report", str(copy), "--no-maps"]) == 0
    assert f"wrote {copy / 'report.md'}, {copy / 'report.html'}" in capsys.readouterr().out
    markdown = (copy / "report.md").read_text()
    assert "## Maps" not in markdown and "## Driving conditions" in markdown
    assert all((copy / link).is_file() for link in _markdown_links(markdown))


@pytest.mark.sumo
def test_a_run_without_scored_samples_gets_a_report_that_says_so(tmp_path_factory):
    doc = {"name": "short", "seed": 2, "run": {"duration_s": 5.0}, "fleet": {"n_trucks": 2},
           "scoring": {"warmup_s": 30.0, "converged_window_s": 10.0}}
    run_dir = tmp_path_factory.mktemp("short") / "run"
    run_experiment(parse_experiment(doc, "short.toml", Path.cwd()), run_dir, progress=False)
    written = write_report(run_dir)
    markdown = (run_dir / "report.md").read_text()
    assert "**No scored samples**" in markdown and "## Fleet table" not in markdown
    assert _markdown_links(markdown) == [] and [p.name for p in written] == ["report.md", "report.html"]
    assert "<b>No scored samples</b>" in (run_dir / "report.html").read_text()


# --------------------------------------------------------------------------- pieces


def test_representative_trucks_are_the_median_and_the_largest():
    metric = pd.Series([0.5, 3.0, 0.2, 1.0, 0.7], index=["a", "b", "c", "d", "e"])
    assert representative_trucks(metric) == {"median": "e", "worst": "b"}
    assert representative_trucks(metric.iloc[:4]) == {"median": "a", "worst": "b"}  # sorted c a d b: lower middle
    assert representative_trucks(pd.Series([1.0], index=["x"])) == {"median": "x"}
    with pytest.raises(ValueError, match="no trucks"):
        representative_trucks(pd.Series([], dtype=float))


def test_fault_spans_cover_each_run_of_active_samples_one_step_past_its_last():
    t = np.arange(10) * 0.1
    active = np.array([1, 0, 0, 1, 1, 1, 0, 0, 0, 1], dtype=bool)
    np.testing.assert_allclose(fault_spans(t, active, 0.1), [(0.0, 0.1), (0.3, 0.6), (0.9, 1.0)])
    assert fault_spans(t, np.zeros(10, bool), 0.1) == []


def test_document_renders_the_same_table_as_markdown_and_html():
    doc = Document("T").heading("S").paragraph("a **b** `c`")
    doc.table(pd.DataFrame({"name": ["x|y", "<z>"], "value": ["1", "2"]}), align="ll")
    doc.image("f/g.png", "cap")
    markdown = doc.markdown()
    assert "| name | value |\n|---|---|\n| x\\|y | 1 |\n| <z> | 2 |" in markdown
    assert "![cap](f/g.png)" in markdown
    html = doc.html()
    assert "<p>a <b>b</b> <code>c</code></p>" in html and "&lt;z&gt;" in html and '<img src="f/g.png"' in html
    with pytest.raises(ValueError, match="align = 'lx'"):
        Document("T").table(pd.DataFrame({"a": [1], "b": [2]}), align="lx")


@pytest.mark.parametrize("x, text", [(0.43312, "0.4331"), (12345.6, "12346"), (np.nan, "—"), (None, "—"),
                                     (-0.000123456, "-0.0001235")])
def test_format_number(x, text):
    assert format_number(x) == text


def test_format_p():
    assert (format_p(0.01234), format_p(3e-7), format_p(np.nan)) == ("0.0123", "< 1e-6", "—")


def test_map_captions_name_the_route_or_the_metric():
    from analysis.report.report import map_caption

    assert map_caption("along_mountain_pass").startswith("mountain_pass: slope error along the route")
    assert map_caption("network_slope_rmse").startswith("network: slope rmse per edge")
    assert map_caption("something_else") == "something_else"


@pytest.mark.sumo
def test_a_summary_from_before_the_newer_metrics_is_named_with_what_it_lacks(tiny_run, tmp_path):
    copy = tmp_path / "old"
    shutil.copytree(tiny_run, copy, ignore=shutil.ignore_patterns(CHECKPOINT_DIR, STEPS_DIR))
    write_summary(copy, load_summary(tiny_run).drop(columns=["gated_share"]))
    with pytest.raises(ValueError, match=rf"old/{SUMMARY_FILE}: no column\(s\) gated_share \(written by an older"):
        write_report(copy)


@pytest.mark.sumo
def test_the_convergence_column_and_its_text_follow_the_runs_tolerance_and_window(report_dir, tiny_run, tmp_path):
    scoring = read_experiment(tiny_run)["scoring"]
    default = (report_dir[0] / "report.md").read_text()
    tolerance_pct, window_s = 100 * scoring["converged_tolerance"], scoring["converged_window_s"]
    assert f"`converged_{tolerance_pct:g}%` = share of trucks whose mass error stayed within {tolerance_pct:g} % over " \
           f"their last {window_s:g} s" in default
    copy = tmp_path / "run"
    shutil.copytree(tiny_run, copy, ignore=shutil.ignore_patterns(CHECKPOINT_DIR, "maps"))
    meta = read_experiment(copy)
    meta["scoring"].update(converged_tolerance=0.02, converged_window_s=25.0)
    write_experiment(copy, meta)
    markdown = (write_report(copy, tmp_path / "out", maps=False)[0]).read_text()
    header = next(line for line in markdown.splitlines() if line.startswith("| estimator | kind | trucks |"))
    assert "converged_2%" in header and "5" not in header.replace("t_conv_5pct_s", "")
    assert "`converged_2%` = share of trucks whose mass error stayed within 2 % over their last 25 s" in markdown
