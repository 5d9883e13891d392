"""``docs/results.md``: the page's assembly. One bundle's stored results (``StoredBundle``)
become its sections (``bundle_sections``, ``calibration_sections``, ``mission_sections``,
``plume_section``); the default bundle's page then goes on with every other shipped bundle
with stored results, one section each, its headings one level down and its links to its own
headings numbered as GitHub numbers repeated anchors."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from oceanlab import paths
from oceanlab.paths import DEFAULT_BUNDLE
from oceanlab.registry import read_manifest
from oceanlab.reporting import markdown as md
from oceanlab.reporting.bundle_data import data_warning
from oceanlab.reporting.bundle_sections import (
    bundle_section,
    manifest_skill_section,
    skill_section,
)
from oceanlab.reporting.calibration_sections import calibration_section
from oceanlab.reporting.generated import generated_note, shown
from oceanlab.reporting.mission_sections import in_source_order, missions_section
from oceanlab.reporting.plume_section import PLUME_HEADING, plume_section
from oceanlab.reporting.stored import (
    PLUME,
    RESULTS_DIR,
    SOURCES,
    TEST_RESULTS,
    TEST_VERIFICATION,
    load_missions,
    load_sources,
    read_json,
)

CONTENTS = ("Contents: [the bundle](#the-bundle) · [skill on the test split]"
            "(#skill-on-the-test-split) · [calibration](#calibration) · [the ensemble in the "
            "manifest](#the-ensemble-in-the-manifest) · [glider missions](#glider-missions)")
HEADING = re.compile(r"^#+ (.+)$", re.MULTILINE)
LOCAL_LINK = re.compile(r"\]\(#([\w-]+)\)")


@dataclass(frozen=True)
class StoredBundle:
    """A bundle's manifest and the stored results of its results folder."""

    results_dir: Path
    bundle_dir: Path
    manifest: dict
    results: dict
    verification: dict | None
    sources: dict
    missions: dict[str, dict]
    plume: dict | None

    @classmethod
    def read(cls, results_dir: str | Path, bundle_dir: str | Path) -> StoredBundle:
        """The bundle's manifest and what its results folder stores."""
        results_dir = Path(results_dir)
        verification, plume = results_dir / TEST_VERIFICATION, results_dir / PLUME
        sources = load_sources(results_dir)
        return cls(results_dir, Path(bundle_dir), read_manifest(bundle_dir),
                   read_json(results_dir / TEST_RESULTS),
                   read_json(verification) if verification.is_file() else None, sources,
                   in_source_order(load_missions(results_dir), sources),
                   read_json(plume) if plume.is_file() else None)

    def inputs(self) -> list[str]:
        """The files the bundle's part of the page is made from, as the page names them."""
        names = [TEST_RESULTS, *([TEST_VERIFICATION] if self.verification else []),
                 *([PLUME] if self.plume else [])]
        return [*(shown(self.results_dir / n) for n in names),
                shown(self.bundle_dir / "manifest.json"),
                *(shown(self.results_dir / n) for n in self.missions)]

    def provenance(self) -> str:
        """Where the commands and notes come from, when ``sources.json`` says ("" if not)."""
        if not self.sources.get("provenance"):
            return ""
        return (f"The commands and notes come from "
                f"{md.code(shown(self.results_dir / SOURCES))}: {self.sources['provenance']}")

    def contents(self) -> str:
        """The links to the sections, the plume's where there is one."""
        if not self.plume:
            return CONTENTS
        return f"{CONTENTS} · [the {PLUME_HEADING}](#{anchor(PLUME_HEADING)})"

    def sections(self) -> list[str]:
        """The bundle, skill, calibration, the manifest's skill, the glider missions and the
        Nino-3.4 plume."""
        return [*bundle_section(self.manifest, shown(self.bundle_dir)),
                *skill_section(self.results, self.manifest, self.sources,
                               shown(self.results_dir / TEST_RESULTS)),
                *calibration_section(self.results, self.manifest, self.verification,
                                     self.missions),
                *manifest_skill_section(self.manifest),
                *missions_section(self.missions, self.sources, str(self.results_dir)),
                *plume_section(self.plume, self.manifest, self.sources,
                               shown(self.results_dir / PLUME))]


def other_bundles(bundle_dir: str | Path) -> list[StoredBundle]:
    """For the default bundle's page, every other shipped bundle with stored test results in
    its ``results_folder``; none for the page of any other bundle."""
    bundle_dir = Path(bundle_dir).resolve()
    if bundle_dir != paths.DEFAULT_BUNDLE.resolve():
        return []
    folders = {b: paths.results_folder(b) for b in paths.shipped_bundles()
               if b.resolve() != bundle_dir}
    return [StoredBundle.read(folder, bundle) for bundle, folder in folders.items()
            if (folder / TEST_RESULTS).is_file()]


def bundle_heading(stored: StoredBundle) -> str:
    """The title of another shipped bundle's section."""
    return f"Bundle {md.code(shown(stored.bundle_dir))}"


def anchor(title: str) -> str:
    """The anchor GitHub gives the first heading ``title`` (repeats get -1, -2 ...)."""
    return re.sub(r"[^\w\- ]", "", title.strip().lower()).replace(" ", "-")


def bundle_links(others: list[StoredBundle]) -> list[str]:
    """The link list to the other bundles' sections ([] when there are none)."""
    if not others:
        return []
    return ["", "Other shipped bundles: " + " · ".join(
        f"[{md.code(shown(o.bundle_dir))}](#{anchor(bundle_heading(o))})" for o in others)]


def other_section(stored: StoredBundle) -> list[str]:
    """Another shipped bundle's part of the page, its headings one level down."""
    parts = [f"## {bundle_heading(stored)}", "", data_warning(stored.manifest), ""]
    if stored.provenance():
        parts += [stored.provenance(), ""]
    return parts + [stored.contents(), "", *("#" + p if p.startswith("#") else p
                                    for p in stored.sections())]


def own_links(text: str, before: str) -> str:
    """``text``, a part of the page after ``before``, with its links to its own headings
    numbered as GitHub numbers the anchors of repeated headings."""
    earlier = Counter(anchor(title) for title in HEADING.findall(before))
    own = {anchor(title) for title in HEADING.findall(text)}

    def target(link: re.Match) -> str:
        """The link, numbered where its heading repeats an earlier one."""
        name = link[1]
        return f"](#{name}-{earlier[name]})" if name in own and earlier[name] else link[0]
    return LOCAL_LINK.sub(target, text)


def results_page(results_dir: str | Path = RESULTS_DIR,
                 bundle_dir: str | Path = DEFAULT_BUNDLE) -> str:
    """``docs/results.md``: the bundle, skill per lead of every model and the glider missions;
    for the default bundle, then a section for each other shipped bundle with stored results."""
    stored = StoredBundle.read(results_dir, bundle_dir)
    others = other_bundles(bundle_dir)
    parts = ["# Results", "",
             generated_note([name for s in (stored, *others) for name in s.inputs()])]
    if stored.provenance():
        parts[-1] += "\n" + stored.provenance()
    parts += ["", data_warning(stored.manifest), "", stored.contents(), *bundle_links(others), "",
              *stored.sections()]
    page = "\n".join(parts).rstrip()
    for other in others:
        page += "\n\n" + own_links("\n".join(other_section(other)).rstrip(), page)
    return page + "\n"
