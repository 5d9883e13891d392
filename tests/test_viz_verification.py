"""The verification figures and the report's verification section on a real evaluation of a
tiny ocean: a Gaussian model with members and its calibrated self."""

import dataclasses

import numpy as np
import pytest
from oceans import drifting_blob_ocean

from oceanlab.data.videos import SplitConfig, make_splits
from oceanlab.distribution import fit_quantile_map
from oceanlab.forecast import Forecast
from oceanlab.protocol.evaluation import evaluate
from oceanlab.protocol.results import load_verification, save_results
from oceanlab.reporting.html import build_report
from oceanlab.viz import skill, verification

SPLIT = SplitConfig(length=30, overlap=10, blocks=4, pattern=("A", "B", "val", "test"))


class Members:
    """Persistence with two members around it, std 0.3."""

    name = "members"

    def forecast(self, video, inits, leads=10):
        mean = np.repeat(video.frames[inits][:, None], leads, axis=1)
        shift = np.float32(0.2) * np.array([-1, 1], np.float32)[None, :, None, None, None]
        return Forecast(mean, np.full_like(mean, 0.3), inits, self.name,
                        samples=mean[:, None] + shift)


class Calibrated(Members):
    name = "members-cal"

    def __init__(self, errors):
        self.errors = errors

    def forecast(self, video, inits, leads=10):
        fc = super().forecast(video, inits, leads)
        return dataclasses.replace(fc, model=self.name, samples=None, errors=self.errors)


@pytest.fixture(scope="module")
def results():
    ocean = drifting_blob_ocean(2, 160, 12, 0, base=15.0, amplitude=2.0, width=8.0,
                                speed=(0.1, 0.15), trend=0.01)
    splits = make_splits(ocean, SPLIT)
    rng = np.random.default_rng(0)
    errors = fit_quantile_map(rng.standard_t(4, (10, 4000)), np.repeat(np.arange(4), 1000))
    return evaluate({"members": Members(), "members-cal": Calibrated(errors)}, splits["test"],
                    scale=4.0, tmin=15.5, tmax=16.5)


def test_every_verification_figure_has_a_trace_per_model(results):
    for build in (verification.pit_histogram, verification.spread_skill,
                  verification.brier_per_lead, verification.band_reliability,
                  verification.band_width_trade):
        fig = build(results)
        assert [t.name for t in fig.data] == ["members", "members-cal"], build.__name__
    ranks = verification.rank_histogram(results, lead=3)
    assert [t.name for t in ranks.data] == ["members"]  # only it has members
    np.testing.assert_allclose(sum(ranks.data[0].y), 1.0)
    per_lead = verification.reliability_per_lead(results)
    assert len(per_lead.data) == 2 * 10 and sum(t.showlegend for t in per_lead.data) == 2
    one = skill.reliability(results, lead=2, models=["members-cal"])
    assert [t.name for t in one.data] == ["members-cal"]


def test_the_report_shows_the_verification_and_it_round_trips(results, tmp_path):
    page = build_report(results)
    assert page.count("Plotly.newPlot") == 11  # 4 skill + 6 verification + rank histogram
    assert "PIT histogram" in page and "Rank histogram" in page
    save_results(results, tmp_path)
    (tmp_path / "results.nc").unlink()
    back = load_verification(tmp_path)
    for name in back.data_vars:
        np.testing.assert_allclose(back[name].values, results[name].values, equal_nan=True)


def test_log_axes_label_powers_of_ten_so_no_label_stands_for_two_values(results):
    cwc = skill.cwc_per_lead(results).layout.yaxis
    assert cwc.type == "log"
    texts = list(cwc.ticktext)
    assert len(set(texts)) == len(texts)  # '5' for 0.5 and for 5 was the fault
    wide = skill.log_axis(np.array([0.004, 0.3, 20.0]))
    assert wide["tickvals"] == pytest.approx([1e-3, 1e-2, 1e-1, 1, 10, 100])
    assert wide["ticktext"] == ["10<sup>−3</sup>", "10<sup>−2</sup>", "10<sup>−1</sup>", "1",
                                "10", "10<sup>2</sup>"]
    assert wide["minor"]["ticks"] == "outside" and 0.5 in wide["minor"]["tickvals"]
    narrow = skill.log_axis(np.array([0.4, 1.8]))  # within a decade: 1-2-5, written out
    assert {"0.5", "1", "2"} <= set(narrow["ticktext"]) and "5" in narrow["ticktext"]
    assert narrow["tickvals"][narrow["ticktext"].index("0.5")] == pytest.approx(0.5)
    # no minor tick's dash on a labelled value (it ran into '0.2' on HadISST's CWC axis)
    minor = np.array(narrow["minor"]["tickvals"])
    assert not np.isclose(minor[:, None], narrow["tickvals"]).any()
    assert np.isclose(minor, 0.3).any() and not np.isclose(minor, 0.2).any()
    for build in (verification.pit_histogram, verification.spread_skill,
                  verification.brier_per_lead):
        axis = build(results).layout.yaxis
        assert axis.type == "log" and axis.ticktext, build.__name__


def test_lead_axes_count_the_datas_steps(results):
    per_lead = (skill.rmse_per_lead, skill.cwc_per_lead, verification.brier_per_lead,
                verification.band_width_trade)
    for build in per_lead:
        assert build(results, lead_unit="months").layout.xaxis.title.text == "lead (months)", \
            build.__name__
        assert build(results).layout.xaxis.title.text == "lead (steps ahead)", build.__name__
    assert skill.lead_title("6-hourly steps") == "lead (6-hourly steps)"


def test_legends_sit_under_the_plot(results):
    for fig in (skill.rmse_per_lead(results), verification.pit_histogram(results)):
        assert fig.layout.legend.orientation == "h" and fig.layout.legend.yref == "container"


def test_rank_histogram_and_reliability_per_lead_say_what_they_leave_out(results):
    ranks = verification.rank_histogram(results)
    assert [t.name for t in ranks.data] == ["members"]
    assert "no members, so no ranks: members-cal" in ranks.layout.title.text
    per_lead = verification.reliability_per_lead(results, models=["members"])
    assert "not drawn: members-cal" in per_lead.layout.title.text
    bottom = [a for a in per_lead.layout if a.startswith("xaxis")
              and per_lead.layout[a].title.text == "nominal coverage"]
    assert len(bottom) == 5  # under each column of the 2 x 5 panels
    assert per_lead.layout.yaxis.title.text == "observed − nominal"
    every = verification.reliability_per_lead(results)
    assert "not drawn" not in every.layout.title.text
