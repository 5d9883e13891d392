"""Every ``oceanlab`` command the docs show is one the command line takes: each line of a
``bash`` block that calls ``oceanlab`` (with its continuation lines) parses with the CLI's own
parser, so an option the docs name and the command lacks fails here."""

import re
import shlex
from pathlib import Path

import pytest

from oceanlab.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
DOCS = ["README.md", *sorted(f"docs/{p.name}" for p in (ROOT / "docs").glob("*.md"))]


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


def test_the_own_data_example_runs_on_the_sample_as_shown(tmp_path, monkeypatch, capsys):
    """``oceanlab data sample`` writes the file the README's own-data example reads, and
    ``data info`` on it prints the lines the README shows (each up to its ``(...)``, if any)."""
    from oceanlab.cli import main

    readme = (ROOT / "README.md").read_text()
    section = readme[readme.index("## Your own data"):readme.index("## The command line")]
    commands = shown_commands(section)
    assert commands[0] == "data sample sst_monthly.nc" and commands[1].startswith("data info")
    monkeypatch.chdir(tmp_path)
    assert main(shlex.split(commands[0])) == 0
    assert main(["data", "sample", "sst_monthly.nc"]) == 2  # never over a file
    capsys.readouterr()
    assert main(shlex.split(commands[1])) == 0
    printed = capsys.readouterr().out.splitlines()
    shown = re.search(r"```\n(shape .*?)```", section, flags=re.S)[1].splitlines()
    for line in shown:  # the README shows some of the lines, each as printed
        start = line.split("(...)")[0].rstrip()
        assert any(out.startswith(start) for out in printed), (line, printed)
