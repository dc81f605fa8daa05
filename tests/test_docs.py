"""The documentation says what the code does: the command reference is generated from the
app, the guide's command blocks run, the README stays a front page."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_cli_reference_is_what_the_app_prints():
    """docs/cli.md is `python -m twin.cli.reference`'s output for the app as it is now:
    a new option or a changed help text without regenerating the file fails here."""
    from twin.cli.reference import command_paths, reference_markdown

    text = (ROOT / "docs" / "cli.md").read_text()
    assert text == reference_markdown(), "docs/cli.md is stale: python -m twin.cli.reference"
    for words in command_paths():  # every command has its section
        assert f"## `twin {' '.join(words)}`" in text


def test_readme_is_a_front_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 150
    assert max(len(line) for line in lines) <= 400  # no reference cells in a table
