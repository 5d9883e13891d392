"""What ``--store`` records, in one place: a bundle's test results, verification, Nino-3.4
plume skill (where its grid covers the box) and glider benchmark go into its manifest and, for
a shipped bundle, into the same JSON files in its results folder
(``oceanlab.paths.results_folder``: ``assets/results/`` for the default bundle,
``assets/results/NAME/`` for ``assets/bundle-NAME``) that the docs are generated from (so the
two never differ and nothing is copied by hand); and a small slice of the test evaluation that
a test recomputes.

The slice: two test videos of the first test region (its first and last), cut to the first
``SLICE_INITS`` inits (fewer where the videos hold fewer), scored by ``evaluate`` exactly as the
whole split was (every model, the same leads, band and normaliser scale). The cut drops only
frames after those inits' last lead, which no forecast of them sees.
"""

from __future__ import annotations

import json
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from oceanlab import atomic
from oceanlab.data.videos import Video, VideoSet
from oceanlab.forecast import Forecaster
from oceanlab.paths import results_folder
from oceanlab.protocol.evaluation import evaluate
from oceanlab.protocol.inputs import Inputs
from oceanlab.protocol.plume import PLUME_MODELS, covering_region, nino34_plume, plume_to_json
from oceanlab.protocol.results import results_to_json
from oceanlab.registry import update_manifest
from oceanlab.training import frames_digest

SLICE_INITS = 3
# manifest field -> its file in a shipped bundle's results folder
SHIPPED_FILES = {"test_results": "test_results.json",
                 "test_verification": "test_verification.json",
                 "missions": "missions_full.json", "plume": "plume.json"}
SOURCES = "sources.json"


def store(bundle: str | Path, command: str, note: str, **fields) -> list[Path]:
    """Record ``fields`` (manifest field -> JSON) in the bundle's manifest and, for a shipped
    bundle, each one of ``SHIPPED_FILES`` in its file in the bundle's ``results_folder``, with
    ``command`` and ``note`` as its entry in that folder's ``sources.json``. Returns the files
    written besides the manifest."""
    update_manifest(bundle, **fields)
    folder = results_folder(bundle)
    if folder is None:
        return []
    sources_file = folder / SOURCES
    sources = json.loads(sources_file.read_text()) if sources_file.is_file() else {}
    written = []
    for field, value in fields.items():
        if field not in SHIPPED_FILES:
            continue
        path = folder / SHIPPED_FILES[field]
        atomic.write_text(path, json.dumps(value, indent=2) + "\n")
        sources[path.name] = {"command": command, "note": note,
                              "stored": datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")}
        written.append(path)
    if written:
        atomic.write_text(sources_file, json.dumps(sources, indent=2) + "\n")
    return written


def stored_plume(inputs: Inputs, models: list[str], indices: list[int]) -> dict | None:
    """``plume_to_json`` of the Nino-3.4 plume of ``PLUME_MODELS`` among ``models`` on the
    test videos ``indices`` (the band calibrated on every validation video); None when none of
    those videos' grids covers the box."""
    splits = inputs.splits()
    test = [splits["test"][i] for i in indices]
    try:
        covering_region(test)
    except ValueError:
        return None
    names = [m for m in PLUME_MODELS if m in models]
    return plume_to_json(nino34_plume(inputs.forecasters(names), {**splits, "test": test},
                                      inputs.spec.leads, inputs.spec.first))


def slice_videos(videos: VideoSet, leads: int, first: int) -> tuple[list[int], list[Video]]:
    """The slice's videos: indices into the split and the videos cut to ``SLICE_INITS``
    inits from ``first`` (the first and last video of the split's first region)."""
    same_region = np.flatnonzero(videos.region_index == videos.region_index[0])
    indices = [int(i) for i in np.unique(same_region[[0, -1]])]
    inits = min(SLICE_INITS, videos.length - leads - first)
    if inits < 1:
        raise ValueError(f"videos of {videos.length} frames hold no init from frame {first} "
                         f"with {leads} leads")
    return indices, [cut(videos[i], first + inits + leads) for i in indices]


def cut(video: Video, frames: int) -> Video:
    """The first ``frames`` frames of ``video``."""
    return Video(video.frames[:frames], video.times[:frames], video.mask, video.lat,
                 video.lon, video.region, video.start)


def slice_results(forecasters: dict[str, Forecaster], videos: list[Video], leads: int,
                  first: int, scale: float | None, tmin: float, tmax: float) -> dict:
    """``results_to_json`` of ``evaluate`` on the slice's videos."""
    return results_to_json(evaluate(forecasters, videos, leads, first, scale, tmin=tmin,
                                    tmax=tmax))


def evaluation_slice(forecasters: dict[str, Forecaster], videos: VideoSet, leads: int, first: int,
               scale: float | None, tmin: float, tmax: float) -> dict:
    """The slice of a test evaluation, with what recomputing it needs: the videos (region,
    starts, frames), leads, first init, scale, band, and the frames' digest (whether a
    recomputation read the same bytes; another CPU may round the synthetic ocean's last
    float32 bit differently)."""
    indices, cut_videos = slice_videos(videos, leads, first)
    return {"videos": indices, "region": cut_videos[0].region,
            "region_index": int(videos.region_index[indices[0]]),
            "starts": [int(v.start) for v in cut_videos], "frames": cut_videos[0].n_frames,
            "inits": list(range(first, cut_videos[0].n_frames - leads)), "leads": leads,
            "first": first,
            "scale": scale, "tmin": tmin, "tmax": tmax,
            "frames_sha256": frames_digest(cut_videos),
            "results": slice_results(forecasters, cut_videos, leads, first, scale, tmin, tmax)}
