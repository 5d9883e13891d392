"""Where oceanlab keeps its cache and where the shipped assets live.

The shipped assets are the pretrained bundles ``bundle-*/`` (``bundle-cpu/`` the default)
and their stored results (``results_folder``: ``results/*.json`` for the default bundle,
``results/NAME/*.json`` for ``bundle-NAME``), kept in the repository's top-level ``assets/``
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
RESULTS_DIR = ASSETS / "results"  # the default bundle's stored results (JSON)


def shipped_bundles() -> list[Path]:
    """The shipped bundles: every ``bundle-*`` folder of the assets holding a
    ``manifest.json``, by name."""
    return sorted(p for p in ASSETS.glob("bundle-*") if (p / "manifest.json").is_file())


def results_folder(bundle: str | Path) -> Path | None:
    """Where the stored results of ``bundle`` live: ``RESULTS_DIR`` for the default bundle,
    ``RESULTS_DIR / NAME`` for another shipped bundle ``bundle-NAME``, None for any other."""
    path = Path(bundle).resolve()
    if path == DEFAULT_BUNDLE.resolve():
        return RESULTS_DIR
    if path in {b.resolve() for b in shipped_bundles()}:
        return RESULTS_DIR / path.name.removeprefix("bundle-")
    return None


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
