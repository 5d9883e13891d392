"""The HTML skill report and the skill figures."""

import json
from html.parser import HTMLParser

import numpy as np
import pytest
import xarray as xr

from oceanlab import viz
from oceanlab.cli import main
from oceanlab.protocol.evaluation import default_levels
from oceanlab.protocol.results import save_results
from oceanlab.reporting.html import build_report, load_missions
from oceanlab.viz import skill
from oceanlab.viz.mission import benchmark_figure

MODELS = ["ensemble", "gp", "persistence", "my-new-model"]
VOID = {"meta", "br", "hr", "img", "input", "link", "col", "area", "base", "source", "wbr"}


def make_results(models=MODELS, leads=10) -> xr.Dataset:
    """A results Dataset shaped like ``oceanlab.protocol.evaluation``'s, with plausible numbers."""
    lead = np.arange(1, leads + 1)
    levels = np.array(default_levels())
    n = len(models)
    growth = np.linspace(0.5, 2.0, n)[:, None]
    rmse = 0.1 + 0.05 * growth * lead
    picp = np.clip(0.9 - 0.03 * growth * lead, 0, 1)
    mpiw = 0.2 + 0.04 * lead * np.ones((n, 1))
    nmpiw = mpiw / 8.0
    cwc = nmpiw * (1 + np.where(picp < 0.68, np.exp(-50 * (picp - 0.68)), 0))
    coverage = np.clip(levels[None, None, :] * (1.2 - 0.05 * growth[..., None]), 0, 1)
    coverage = np.broadcast_to(coverage, (n, leads, len(levels)))
    ml = ("model", "lead")
    return xr.Dataset(
        {"rmse": (ml, rmse), "mae": (ml, 0.8 * rmse), "picp": (ml, picp), "mpiw": (ml, mpiw),
         "nmpiw": (ml, nmpiw), "cwc": (ml, cwc), "crps": (ml, 0.6 * rmse),
         "coverage": (("model", "lead", "level"), coverage),
         "count": (ml, np.full((n, leads), 1000))},
        coords={"model": models, "lead": lead, "level": levels},
        attrs={"n_videos": 3, "n_inits": 540, "split": "test", "data": "tiny", "z": 1.0,
               "scale": 8.0, "first_init": 10},
    )


def make_missions(models=MODELS) -> xr.Dataset:
    planners = ["mcts", "exhaustive"]
    shape = (len(models), len(planners))
    rng = np.random.default_rng(0)
    return xr.Dataset(
        {"ratio_mean": (("model", "planner"), rng.uniform(0.3, 0.9, shape)),
         "ratio_sem": (("model", "planner"), rng.uniform(0.01, 0.05, shape)),
         "ratio_max5": (("model", "planner"), rng.uniform(0.5, 1.0, shape)),
         "pooled_ratio": (("model", "planner"), rng.uniform(0.3, 0.9, shape))},
        coords={"model": models, "planner": planners},
    )


class TagChecker(HTMLParser):
    """Checks that every non-void tag is closed in order."""

    def __init__(self):
        super().__init__()
        self.stack, self.tags, self.errors = [], [], []

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        if tag not in VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"unexpected </{tag}> (open: {self.stack[-3:]})")
        else:
            self.stack.pop()


def check_html(page: str) -> TagChecker:
    checker = TagChecker()
    checker.feed(page)
    checker.close()
    assert not checker.errors, checker.errors[:5]
    assert not checker.stack, checker.stack
    return checker


@pytest.mark.parametrize("builder", [skill.rmse_per_lead, skill.cwc_per_lead,
                                     skill.mpiw_vs_picp, skill.reliability])
def test_one_trace_per_model(builder):
    ds = make_results()
    fig = builder(ds)
    assert [t.name for t in fig.data] == MODELS
    colors = [t.line.color for t in fig.data]
    assert colors[0] == skill.MODEL_COLORS["ensemble"] and len(set(colors)) == len(MODELS)


def test_figure_contents():
    ds = make_results()
    fig3 = skill.rmse_per_lead(ds)
    np.testing.assert_allclose(fig3.data[1].y, ds["rmse"].sel(model="gp"))
    assert skill.cwc_per_lead(ds).layout.yaxis.type == "log"
    fig5 = skill.mpiw_vs_picp(ds)
    np.testing.assert_allclose(fig5.data[0].x, ds["picp"].sel(model="ensemble"))
    np.testing.assert_allclose(fig5.data[0].y, ds["mpiw"].sel(model="ensemble"))
    sizes = np.asarray(fig5.data[0].marker.size)
    assert np.all(np.diff(sizes) > 0)  # markers grow with lead
    assert any(s.x0 == s.x1 == 0.68 for s in fig5.layout.shapes)
    rel = skill.reliability(ds)
    np.testing.assert_allclose(rel.data[0].x, ds["level"])
    assert any(s.x0 == s.y0 == 0 and s.x1 == s.y1 == 1 for s in rel.layout.shapes)
    one_lead = skill.reliability(ds, lead=3)
    np.testing.assert_allclose(one_lead.data[2].y, ds["coverage"].sel(model="persistence", lead=3))


def test_colors_are_stable():
    assert skill.model_color("gp") == skill.model_color("gp", ["x", "gp"])
    assert skill.model_color("new", ["a", "new"]) != skill.model_color("a", ["a", "new"])
    assert skill.model_color("new") == skill.model_color("new")


def test_summary_table():
    table = skill.summary_table(make_results())
    assert list(table.index) == MODELS
    assert ("RMSE (°C)", 5) in table.columns
    assert table.loc["gp", ("PICP", 10)] == pytest.approx(
        float(make_results()["picp"].sel(model="gp", lead=10)))
    short = skill.summary_table(make_results(leads=3))
    assert {lead for _, lead in short.columns} == {1, 3}  # the results' own first and last lead


def test_report_page():
    page = build_report(make_results())
    checker = check_html(page)
    assert page.count("Plotly.newPlot") == 4
    assert page.count("plotly.js v") == 1  # the library is inlined once
    assert checker.tags.count("table") == 1 and "RMSE (°C)" in page and "my-new-model" in page
    assert "Glider missions" not in page


def test_mission_section():
    missions = make_missions()
    fig = viz.mission_scores(missions)
    assert [t.name for t in fig.data] == ["mcts", "exhaustive"]
    np.testing.assert_allclose(fig.data[1].y, missions["ratio_mean"].sel(planner="exhaustive"))
    np.testing.assert_allclose(fig.data[1].error_y.array,
                               missions["ratio_sem"].sel(planner="exhaustive"))
    single = viz.mission_scores(missions.sel(planner="mcts"))
    assert len(single.data) == 1 and list(single.data[0].x) == MODELS
    page = build_report(make_results(), missions)
    check_html(page)
    assert page.count("Plotly.newPlot") == 5 and "Glider missions" in page


def test_benchmark_figure_bars_the_forecast_planners_and_lines_the_blind_ones():
    missions = make_missions().reindex(planner=["mcts", "exhaustive", "lawnmower"])
    missions["ratio_mean"].loc[{"planner": "lawnmower"}] = 0.25  # the same for every model
    missions["ratio_sem"].loc[{"planner": "lawnmower"}] = 0.02
    fig = benchmark_figure(missions, ("lawnmower",))  # no pooled SEM: each planner's own mean ratio
    assert [t.name for t in fig.data] == ["mcts", "exhaustive", "lawnmower (ignores the forecast)"]
    assert [t.type for t in fig.data] == ["bar", "bar", "scatter"]  # a line across the models
    assert list(fig.data[0].x) == MODELS and list(fig.data[2].y) == [0.25] * len(MODELS)
    np.testing.assert_allclose(fig.data[1].y, missions["ratio_mean"].sel(planner="exhaustive"))
    assert [a.text for a in fig.layout.annotations] == ["perfect knowledge"]
    pooled = missions.assign(pooled_ratio_exh=missions["ratio_mean"] / 2,
                             pooled_ratio_exh_sem=missions["ratio_sem"] / 2)
    common = benchmark_figure(pooled, ("lawnmower",))  # with it: the pooled ratio to one yardstick
    np.testing.assert_allclose(common.data[0].y, missions["ratio_mean"].sel(planner="mcts") / 2)
    assert common.layout.yaxis.title.text == "score / exhaustive planner on the truth"
    page = build_report(make_results(), missions)
    assert "Glider missions (paper fig. 6)" in page


def test_load_missions_json_layouts(tmp_path):
    nested = {"ensemble": {"mcts": {"ratio_mean": 0.8, "ratio_sem": 0.1}},
              "gp": {"mcts": {"ratio_mean": 0.5, "ratio_sem": 0.05}}}
    (tmp_path / "missions.json").write_text(json.dumps(nested))
    ds = load_missions(tmp_path)
    assert ds["ratio_mean"].dims == ("model", "planner")
    assert float(ds["ratio_mean"].sel(model="gp", planner="mcts")) == 0.5
    flat = {"ensemble": {"ratio_mean": 0.8}, "gp": {"ratio_mean": 0.5}}
    (tmp_path / "missions.json").write_text(json.dumps(flat))
    assert list(load_missions(tmp_path)["ratio_mean"].values) == [0.8, 0.5]
    (tmp_path / "missions.json").write_text(json.dumps(make_missions().to_dict()))
    xr.testing.assert_allclose(load_missions(tmp_path), make_missions())
    summary = {"settings": {"runs": 5, "videos": 40}, "perfect_mean": {"mcts": 110.0},
               "summary": {"ensemble": {"mcts": {"ratio_mean": 0.9, "ratio_sem": None}}}}
    (tmp_path / "missions.json").write_text(json.dumps(summary))  # oceanlab mission's
    ds = load_missions(tmp_path)
    assert ds.attrs["videos"] == 40 and float(ds["perfect_mean"].sel(planner="mcts")) == 110
    assert float(ds["ratio_mean"].sel(model="ensemble", planner="mcts")) == 0.9
    assert np.isnan(float(ds["ratio_sem"].sel(model="ensemble", planner="mcts")))
    (tmp_path / "missions.json").write_text(json.dumps({"a": {"score": 1}}))
    with pytest.raises(ValueError, match="ratio_mean"):
        load_missions(tmp_path)


def test_cli_report(tmp_path):
    results = tmp_path / "results"
    save_results(make_results(), results)
    out = tmp_path / "report.html"
    assert main(["report", "--results", str(results), "--out", str(out)]) == 0
    assert out.read_text().count("Plotly.newPlot") == 4
    make_missions().to_netcdf(results / "missions.nc")  # found in the results folder
    assert main(["report", "--results", str(results)]) == 0
    page = (results / "report.html").read_text()
    check_html(page)
    assert page.count("Plotly.newPlot") == 5
    assert main(["report", "--results", str(tmp_path / "none")]) == 2
