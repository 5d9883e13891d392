"""Videos, splits and the normaliser."""

import re

import numpy as np
import pytest

from oceanlab.data.synthetic import N_FRAMES, generate
from oceanlab.data.videos import (
    MIN_SPLIT_VIDEOS,
    SPLITS,
    Normaliser,
    SplitConfig,
    auto_split,
    describe_split,
    make_splits,
    split_sizes,
)


@pytest.fixture(scope="module")
def default_shape_ocean():
    """The default set's shape (10 regions, 3104 frames) on a 16x16 grid: cheap, same splits."""
    return generate(size=16)


def test_default_split_sizes(default_shape_ocean):
    splits = make_splits(default_shape_ocean)
    assert {name: len(videos) for name, videos in splits.items()} == {
        "A": 120, "B": 80, "val": 80, "test": 40}
    for videos in splits.values():
        assert videos.frames().shape[1] == 200


def test_no_frame_shared_between_splits(default_shape_ocean):
    splits = make_splits(default_shape_ocean)
    ids = {name: splits[name].frame_ids() for name in SPLITS}
    for i, a in enumerate(SPLITS):
        for b in SPLITS[i + 1:]:
            assert not ids[a] & ids[b], f"splits {a} and {b} share frames"


def test_videos_overlap_by_150_frames_inside_a_split(default_shape_ocean):
    videos = make_splits(default_shape_ocean)["A"]
    same_region = videos.start[videos.region_index == videos.region_index[0]]
    assert 50 in np.diff(np.sort(same_region))


def test_video_frames_match_the_series(default_shape_ocean):
    videos = make_splits(default_shape_ocean)["test"]
    video = videos[3]
    r = int(videos.region_index[3])
    series = default_shape_ocean["sst"].values[r]
    np.testing.assert_array_equal(video.frames, series[video.start:video.start + 200])
    assert video.times[0] == default_shape_ocean["time"].values[video.start]


def test_take_keeps_the_chosen_videos_in_order(default_shape_ocean):
    videos = make_splits(default_shape_ocean)["val"]
    taken = videos.take([5, 1])
    assert len(taken) == 2 and taken[0].start == videos[5].start
    np.testing.assert_array_equal(taken.frames(), videos.frames()[[5, 1]])
    np.testing.assert_array_equal(taken.masks(), videos.masks()[[5, 1]])


def test_rotated_pattern_gives_the_test_split_every_season(default_shape_ocean):
    test = make_splits(default_shape_ocean)["test"]
    months = {int(str(default_shape_ocean["time"].values[s])[5:7]) for s in test.start}
    assert len(months) >= 8
    fixed = make_splits(default_shape_ocean, SplitConfig(rotate=False))["test"]
    assert len(set(fixed.start)) < len(set(test.start))


def test_split_parameters_for_short_monthly_data(small_ocean):
    config = SplitConfig(length=40, overlap=20, blocks=4, pattern=("A", "B", "val", "test"))
    splits = make_splits(small_ocean, config)
    assert all(len(v) > 0 for v in splits.values())
    assert splits["A"][0].frames.shape == (40, *small_ocean["sst"].shape[2:])


def test_too_small_data_says_what_would_fit(small_ocean):
    with pytest.raises(ValueError, match="at most 100 frames"):
        make_splits(small_ocean)  # 800 frames / 8 blocks = 100 < 200
    with pytest.raises(ValueError, match="no block"):
        make_splits(small_ocean, SplitConfig(length=50, overlap=0, blocks=2, pattern=("A", "B")))
    with pytest.raises(ValueError, match="overlap"):
        SplitConfig(length=10, overlap=10)


def test_normaliser_fits_on_water_and_inverts(small_ocean):
    frames = small_ocean["sst"].values
    norm = Normaliser.fit(frames)
    water = np.isfinite(frames)
    unit = norm.transform(frames)
    assert unit[water].min() == pytest.approx(0.0, abs=1e-6)
    assert unit[water].max() == pytest.approx(1.0, abs=1e-6)
    assert np.all(unit[~water] == 0.0)
    assert np.isnan(norm.transform(frames, fill=None)[~water]).all()
    np.testing.assert_allclose(norm.inverse(unit)[water], frames[water], atol=1e-4)
    assert Normaliser.from_dict(norm.to_dict()) == norm
    with pytest.raises(ValueError, match="all land"):
        Normaliser.fit(np.full((3, 4), np.nan))


def test_default_frame_count_is_eight_blocks_of_four_videos():
    assert SplitConfig().videos_per_block(N_FRAMES // 8) == 4



def test_auto_split_keeps_the_papers_split_on_long_series():
    assert auto_split(3104, 10, min_frames=21) == SplitConfig()


def test_auto_split_fits_a_monthly_series_and_counts_match_the_videos_cut():
    config = auto_split(54, 4, min_frames=13)
    assert config.length >= 13
    sizes = split_sizes(54, 4, config)
    assert min(sizes.values()) >= MIN_SPLIT_VIDEOS
    splits = make_splits(generate(regions=4, n_frames=54, size=16), config)
    assert {name: len(videos) for name, videos in splits.items()} == sizes
    assert f"videos of {config.length} frames" in describe_split(config, sizes)


def test_auto_split_says_how_many_frames_would_fit():
    with pytest.raises(ValueError, match=r"too few") as failure:
        auto_split(30, 1, min_frames=21)
    needed = int(re.search(r"(\d+) frames would fit", str(failure.value)).group(1))
    auto_split(needed, 1, 21)
    with pytest.raises(ValueError):
        auto_split(needed - 1, 1, 21)
