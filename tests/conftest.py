"""Session fixtures shared by the whole suite."""

import os
import sys

import pytest

from oceanlab.data.synthetic import generate


@pytest.fixture(scope="session", autouse=True)
def _private_cache(tmp_path_factory):
    """Point OCEANLAB_CACHE at a per-session temp folder, so tests never touch the user's cache."""
    previous = os.environ.get("OCEANLAB_CACHE")
    os.environ["OCEANLAB_CACHE"] = str(tmp_path_factory.mktemp("oceanlab-cache"))
    yield
    if previous is None:
        os.environ.pop("OCEANLAB_CACHE", None)
    else:
        os.environ["OCEANLAB_CACHE"] = previous


@pytest.fixture(autouse=True)
def _keep_main_module():
    """Streamlit's AppTest leaves ``app.py`` as ``sys.modules["__main__"]``; worker processes
    started later by spawn (dask's nannies) would then run the app. Put the real one back."""
    main = sys.modules.get("__main__")
    yield
    if main is not None:
        sys.modules["__main__"] = main


@pytest.fixture(scope="session")
def local_cluster():
    """A dask ``LocalCluster`` of 2 single-thread worker processes, shared by the session."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0") as cluster:
        yield cluster


@pytest.fixture(scope="session")
def small_ocean():
    """Two regions, 800 six-hourly frames of the synthetic ocean (a few seconds to make)."""
    return generate(regions=2, n_frames=800)


@pytest.fixture(scope="session")
def hadisst_bundle(tmp_path_factory):
    """A tiny bundle trained on HadISST, whose grid covers the Nino-3.4 box (seconds)."""
    from hadisst_bundles import train_hadisst

    return train_hadisst(tmp_path_factory.mktemp("hadisst") / "bundle")
