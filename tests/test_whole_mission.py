"""The whole mission planned on the truth (the strong yardstick) against enumerated optima."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from oceanlab.data.videos import Video
from oceanlab.planning import ExhaustivePlanner, perfect_forecast, run_mission
from oceanlab.planning.whole_mission import (
    FAR,
    WholeMissionPlanner,
    mission_hits,
    mission_optimum,
    path_scores,
    steps_to_band,
)
from oceanlab.planning.world import MOVES, available_moves, check_path


def small_mission(seed: int, steps: int, size: int = 6, density: float = 0.3):
    """(hits (steps, y, x), water, start) with random land and random in-band cells."""
    rng = np.random.default_rng(seed)
    water = rng.random((size, size)) > 0.2
    cells = np.argwhere(water)
    start = tuple(int(v) for v in cells[rng.integers(len(cells))])
    return rng.random((steps, size, size)) < density, water, start


def enumerated_optimum(hits, water, start) -> int:
    """Best score over every sequence of moves, in plain Python (the mission's rule: a step
    scores on a cell new to the mission that is in band; a walled-in glider stays)."""
    best = 0
    for seq in itertools.product(range(4), repeat=len(hits)):
        cell, seen, score, legal = start, {start}, 0, True
        for k, a in enumerate(seq):
            moves = available_moves(water, cell)
            if moves.any():
                if not moves[a]:
                    legal = False
                    break
                cell = (cell[0] + int(MOVES[a, 0]), cell[1] + int(MOVES[a, 1]))
            score += int(cell not in seen and bool(hits[k][cell]))
            seen.add(cell)
        if legal:
            best = max(best, score)
    return best


@pytest.mark.parametrize("seed", range(4))
def test_the_optimum_is_the_enumerated_one(seed):
    hits, water, start = small_mission(seed, steps=6)
    score, path, proven = mission_optimum(hits, water, start)
    assert proven and score == enumerated_optimum(hits, water, start)
    assert path_scores(hits, path).sum() == score
    check_path(path, water)


def test_a_beam_that_holds_every_path_finds_the_optimum():
    """Wide enough to keep every state (4**steps), the beam search alone is exhaustive."""
    for seed in range(6):
        hits, water, start = small_mission(10 + seed, steps=6, density=0.4)
        planner = WholeMissionPlanner(width=4**6, per_cell=4**6, window=0)
        plan = planner.plan(hits, water, start)
        assert plan.total_score == mission_optimum(hits, water, start)[0]


def test_the_yardstick_is_near_the_optimum_on_small_missions():
    """Default settings on 30 random 8-step missions: at the optimum on at least 90% of them,
    never more than one cell short, 99% of the optimum in total."""
    found, optimum = [], []
    for seed in range(30):
        hits, water, start = small_mission(100 + seed, steps=8, size=7)
        plan = WholeMissionPlanner().plan(hits, water, start)
        check_path(plan.path, water)
        assert plan.total_score == path_scores(hits, plan.path).sum()
        found.append(plan.total_score)
        optimum.append(mission_optimum(hits, water, start)[0])
    found, optimum = np.array(found), np.array(optimum)
    assert (found <= optimum).all() and (found >= optimum - 1).all()
    assert np.mean(found == optimum) >= 0.9
    assert found.sum() >= 0.99 * optimum.sum()


def test_trivial_missions_score_all_or_nothing():
    water = np.ones((5, 5), dtype=bool)
    planner = WholeMissionPlanner(width=16)
    assert planner.plan(np.zeros((8, 5, 5), bool), water, (2, 2)).total_score == 0
    assert planner.plan(np.ones((8, 5, 5), bool), water, (2, 2)).total_score == 8
    walled = np.zeros((5, 5), dtype=bool)
    walled[2, 2] = True
    plan = planner.plan(np.ones((8, 5, 5), bool), walled, (2, 2))
    assert plan.total_score == 0 and (plan.path == [2, 2]).all()


def corridor_video(n_frames: int = 60) -> Video:
    """One row of water 60 cells long: 3 in-band cells 3-5 cells west of the start (30), a
    19-cell in-band strip 11-29 cells east: a 10-step horizon sees only the western ones."""
    frames = np.full((n_frames, 3, 60), np.nan, dtype=np.float32)
    frames[:, 1] = 15.0
    frames[:, 1, 25:28] = 17.25
    frames[:, 1, 41:] = 17.25
    mask = np.isfinite(frames[0])
    times = np.datetime64("2014-03-01T03") + np.arange(n_frames) * np.timedelta64(6, "h")
    lat, lon = np.meshgrid(np.arange(3.0), np.arange(60.0), indexing="ij")
    return Video(frames, times, mask, lat, lon, region="corridor")


def test_the_whole_mission_sees_past_the_horizon():
    video = corridor_video()
    first, end, start = 10, 40, (1, 30)
    truth = perfect_forecast(video, np.arange(first, end), 10)
    myopic = run_mission(video, truth, ExhaustivePlanner(), start=start, first=first, end=end)
    hits = mission_hits(video.frames, video.mask, 17.0, 17.5, first, end)
    plan = WholeMissionPlanner().plan(hits, video.mask, start)
    assert plan.total_score == mission_optimum(hits, video.mask, start)[0] == 19
    assert myopic.total_score < plan.total_score
    assert path_scores(hits, myopic.positions).sum() == myopic.total_score  # the same rule
    seeded = WholeMissionPlanner(width=1, window=0).plan(hits, video.mask, start,
                                                         seeds=[myopic.positions])
    assert seeded.total_score >= myopic.total_score  # never below a seed


def test_steps_to_band_go_around_land():
    water = np.ones((3, 5), dtype=bool)
    water[0:2, 2] = False  # a wall with a gap in the bottom row
    hits = np.zeros((12, 3, 5), dtype=bool)
    hits[:, 0, 4] = True
    far = steps_to_band(hits, water)
    assert far[0, 0, 0] == 8  # 4 moves to the gap at (2, 2), 4 more up to (0, 4)
    assert far[0, 0, 3] == 1 and far[4, 0, 0] == 8
    assert far[5, 0, 0] == FAR and far[12, 0, 3] == FAR  # too late, and after the mission


def test_bad_input_is_refused():
    hits, water, start = small_mission(0, steps=5)
    land = tuple(int(v) for v in np.argwhere(~water)[0])
    planner = WholeMissionPlanner(width=8)
    with pytest.raises(ValueError, match="on land"):
        planner.plan(hits, water, land)
    with pytest.raises(ValueError, match="hits must be"):
        planner.plan(hits[:, :3], water, start)
    with pytest.raises(ValueError, match="at least one step"):
        planner.plan(hits[:0], water, start)
    with pytest.raises(ValueError, match="seed path"):
        planner.plan(hits, water, start, seeds=[np.array([start] * 3)])
    with pytest.raises(ValueError, match="horizon"):
        WholeMissionPlanner(horizon=64)
    with pytest.raises(ValueError, match="width"):
        WholeMissionPlanner(width=0)
    with pytest.raises(ValueError, match="first < end"):
        mission_hits(np.zeros((20, 6, 6)), water, 17.0, 17.5, 10, 20)


def test_glider_tables_show_the_whole_mission_yardstick_and_read_old_files():
    """The docs' glider tables have the whole-mission columns; a stored file made before them
    (no ``*_whole`` summaries) still renders, with – there."""
    import copy

    from oceanlab.reporting.mission_sections import mission_rows
    from oceanlab.reporting.readme import FULL_PROTOCOL
    from oceanlab.reporting.stored import RESULTS_DIR, read_json

    stored = read_json(RESULTS_DIR / FULL_PROTOCOL)
    old, new = copy.deepcopy(stored), copy.deepcopy(stored)
    for planners in old["summary"].values():
        for s in planners.values():
            for key in [k for k in s if "_whole" in k]:
                del s[key]
    for planners in new["summary"].values():
        for s in planners.values():
            s.update(pooled_ratio_whole=0.5 * s["pooled_ratio"], pooled_ratio_whole_sem=0.01,
                     ratio_whole_max5=0.25)
    mcts = new["summary"]["ensemble"]["mcts"]
    old_rows, new_rows = mission_rows(old["summary"]), mission_rows(new["summary"])
    assert old_rows[0][6:8] == ["–", "–"]
    assert new_rows[0][6:8] == [f"{mcts['pooled_ratio_whole']:.3f} ± 0.010", "0.250"]
