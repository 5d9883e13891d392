"""Where oceanlab keeps its cache and where the shipped assets live.

The shipped assets are the pretrained bundles ``bundle-*/`` (``bundle-cpu/`` the default)
and the stored results ``results/*.json``, kept in the repository's top-level ``assets/``
folder. A wheel (``pip install .``) carries them as package data in ``oceanlab/assets/``; a
source checkout or an editable install (``pip install -e .``) reads them from ``assets/``
beside the package.
"""

import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent


def _assets_dir() -> Path:
    """``oceanlab/assets`` when installed from a wheel, else the checkout's ``assets/``."""
    installed = _PACKAGE / "assets"
    return installed if installed.is_dir() else _PACKAGE.parent / "assets"


ASSETS = _assets_dir()
DEFAULT_BUNDLE = ASSETS / "bundle-cpu"
RESULTS_DIR = ASSETS / "results"  # the shipped bundle's stored results (JSON)


def shipped_bundles() -> list[Path]:
    """The shipped bundles: every ``bundle-*`` folder of the assets holding a
    ``manifest.json``, by name."""
    return sorted(p for p in ASSETS.glob("bundle-*") if (p / "manifest.json").is_file())


def cache_dir() -> Path:
    """The cache folder: ``$OCEANLAB_CACHE``, else ``$XDG_CACHE_HOME/oceanlab``,
    else ``~/.cache/oceanlab``."""
    root = os.environ.get("OCEANLAB_CACHE")
    if root:
        path = Path(root)
    else:
        path = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "oceanlab"
    path.mkdir(parents=True, exist_ok=True)
    return path
