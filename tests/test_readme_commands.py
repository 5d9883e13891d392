"""Every ``oceanlab`` command the docs show is one the command line takes: each line of a
``bash`` block that calls ``oceanlab`` (with its continuation lines) parses with the CLI's own
parser, so an option the docs name and the command lacks fails here."""

import re
import shlex
from pathlib import Path

import pytest

from oceanlab.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = ["README.md", "docs/data.md", "docs/design.md"]


def shown_commands(text: str) -> list[str]:
    """The ``oceanlab ...`` commands of the ``bash`` blocks of ``text``, continuations joined,
    environment assignments and ``.venv/bin/`` prefixes dropped (usage synopses left out)."""
    commands = []
    for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S):
        for line in block.replace("\\\n", " ").splitlines():
            line = line.split("  #")[0].strip()
            words = shlex.split(line, comments=True) if line else []
            while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):
                words.pop(0)
            synopsis = any(word.startswith("[") for word in words)  # usage, as `[--seed N]`
            if words and words[0].removeprefix(".venv/bin/") == "oceanlab" and not synopsis:
                commands.append(shlex.join(words[1:]))
    return commands


def test_the_docs_show_commands():
    assert len(shown_commands((ROOT / "README.md").read_text())) >= 8


@pytest.mark.parametrize("command", sorted({c for doc in DOCS
                                            for c in shown_commands((ROOT / doc).read_text())}))
def test_a_command_the_docs_show_parses(command):
    try:
        build_parser().parse_args(shlex.split(command))
    except SystemExit as exit_:
        pytest.fail(f"oceanlab {command}: the parser refused it (exit {exit_.code})")
