"""What a bundle's data are, in words: its source, where it comes from, what one frame
(one lead) spans, and the warning that heads its part of the results page."""

from __future__ import annotations

from pathlib import Path

from oceanlab.data.sources import NAMED_SOURCES, source_name
from oceanlab.reporting import markdown as md

SYNTHETIC_STEP = "6 hours"  # one frame of the synthetic ocean


def data_text(data: dict) -> str:
    """The manifest's ``data`` in words, never a machine's path."""
    if data.get("source") == "synthetic":
        return f"synthetic ocean (seed {data.get('seed')})"
    return data.get("description") or md.code(Path(str(data.get("path"))).name)


def frame_step(manifest: dict) -> str | None:
    """How long one frame of the bundle's data is ('6 hours'); None where the manifest does
    not tell (a file that is not a named source)."""
    data = manifest.get("data", {})
    if data.get("source") == "synthetic":
        return SYNTHETIC_STEP
    named = source_name(data.get("path"))
    return NAMED_SOURCES[named].step if named else None


def data_origin(manifest: dict) -> str:
    """What the bundle was trained and scored on, in words."""
    data = manifest.get("data", {})
    if data.get("source") == "synthetic":
        return f"the embedded synthetic ocean (seed {data.get('seed')})"
    named = source_name(data.get("path"))
    if named is None:
        return data_text(data)
    return f"{NAMED_SOURCES[named].title}; `--data {named}`, see docs/data.md"


def data_warning(manifest: dict) -> str:
    """What the page's figures are figures of: the synthetic ocean, a named real source or a
    file."""
    data, origin = manifest.get("data", {}), data_origin(manifest)
    if data.get("source") == "synthetic":
        return (f"> **Synthetic data.** The bundle was trained and scored on {origin}, not on "
                "real observations: these figures compare the methods on that ocean only.")
    if source_name(data.get("path")):
        return f"> **Real data.** The bundle was trained and scored on {origin}."
    return f"> The bundle was trained and scored on {origin}."
