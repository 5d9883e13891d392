"""Where oceanlab keeps its cache and where the shipped assets live."""

import os
from pathlib import Path

ASSETS = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_BUNDLE = ASSETS / "bundle-cpu"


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
