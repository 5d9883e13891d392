"""The core's messages in the app's words: the core (``oceanlab.data``, ``DataSpec``) speaks
in command-line options (``--split auto``, ``(CLI --units)``); the app's pages name their own
fields instead (Split, Units, Leads, Tile) and drop remedies that have no field on the page.
"""

from __future__ import annotations

import re

# (pattern, replacement), applied in order; the first ones are the longer phrases.
PAGE_WORDS = (
    (r" ?\(pass units=\.\.\. / CLI --units to override\)", " (set Units to override)"),
    (r"pass units=\.\.\. \(CLI --units\)", "set Units"),
    (r"pass anomaly=True \(CLI --anomaly\)", "set Values to temperature anomalies"),
    (r"read it without anomaly=True \(CLI --anomaly\)", "set Values to temperatures"),
    (r"tiled without --anomaly", "tiled as temperatures"),
    (r"with var=\.\.\. \(CLI --var\)", "in Variable"),
    (r" ?\(CLI --var\)", " (Variable)"),
    (r"name it with time=\.\.\. \(CLI --time\)", "pick it in Time"),
    (r"\(CLI --time (\S+)\)", r"(Time: \1)"),
    (r"depth=('[^']*') \(CLI --depth \S+\)", r"Depth axis \1"),
    (r"name them with lat=\.\.\. lon=\.\.\. \(CLI --lat --lon\)",
     "the app cannot name them: cut the file into an ocean file with `oceanlab data tile "
     "--lat NAME --lon NAME` and upload that"),
    (r", so min_water=\S+ \(CLI --min-water\) would keep it", ""),
    (r"use --split auto", "set Split to auto"),
    (r", longer videos, fewer leads or an earlier --first", ", longer videos or fewer Leads"),
    (r"or use fewer leads, an earlier first init or more tiles \(a smaller --tile\)",
     "or fewer Leads or more tiles (a smaller Tile)"),
    (r"an earlier first init", "fewer Leads"),
    (r"(?<![\w-])--split\b", "Split"),
    (r"(?<![\w-])--tile\b", "Tile"),
    (r"(?<![\w-])--leads\b", "Leads"),
)


def for_page(text: str, name: str | None = None) -> str:
    """``text`` (a core error) with the page's field names for the CLI's options, and without
    a leading '<name> cannot be used: ' (the page says that once itself)."""
    if name:
        text = re.sub(rf"^(?:(?:file |anomaly file )?{re.escape(name)} cannot be used: )+", "",
                      text)
    for pattern, replacement in PAGE_WORDS:
        text = re.sub(pattern, replacement, text)
    return text
