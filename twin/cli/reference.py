"""The command reference ``docs/cli.md``, generated from the Typer app.

``python -m twin.cli.reference`` rewrites ``docs/cli.md``; ``--check`` exits 1 when the file
differs from what the app would give (the test suite runs the same comparison). Every
command's section is its ``--help`` text with the terminal width fixed (click wraps it at
80 columns), so the reference says exactly what ``twin COMMAND --help`` says.
"""

from __future__ import annotations

import sys
from pathlib import Path

#: Where the reference lives, from the repository root.
REFERENCE = Path(__file__).resolve().parents[2] / "docs" / "cli.md"
#: Columns of the help text (fixed, so that the file does not depend on the terminal).
WIDTH = 100

HEADER = """# `twin` command reference

Generated from the command-line app by `python -m twin.cli.reference` (do not edit by
hand: `tests/test_docs.py` fails when this file and the app differ). Every section is what
`twin COMMAND --help` prints. A walk-through of planning your own bridge is in
[guide.md](guide.md); the front page is [README.md](../README.md).
"""


def command_paths() -> list[list[str]]:
    """Every command of the app as its words after ``twin`` (groups before their
    commands, in the order the app lists them)."""
    from twin.cli.main import app

    out: list[list[str]] = []

    def walk(t, prefix: list[str]) -> None:
        for info in t.registered_commands:
            out.append([*prefix, info.name or info.callback.__name__.replace("_", "-")])
        for group in t.registered_groups:
            out.append([*prefix, group.name])
            walk(group.typer_instance, [*prefix, group.name])

    walk(app, [])
    return out


def help_text(words: list[str]) -> str:
    """What ``twin WORDS --help`` prints at :data:`WIDTH` columns, trailing spaces cut."""
    from typer.testing import CliRunner

    from twin.cli.main import app

    env = {"COLUMNS": str(WIDTH), "TERMINAL_WIDTH": str(WIDTH), "NO_COLOR": "1", "TERM": "dumb"}
    res = CliRunner().invoke(app, [*words, "--help"], env=env, prog_name="twin")
    if res.exit_code != 0:
        raise RuntimeError(f"twin {' '.join(words)} --help exited {res.exit_code}")
    return "\n".join(line.rstrip() for line in res.output.strip("\n").splitlines())


def reference_markdown() -> str:
    """The whole of ``docs/cli.md``: a contents list, then one section per command."""
    paths = command_paths()
    parts = [HEADER, "## Commands\n"]
    parts += [f"- [`twin {' '.join(p)}`](#{_anchor(p)})" for p in paths]
    parts.append("")
    for words in [[], *paths]:
        title = " ".join(["twin", *words])
        parts += [f"## `{title}`\n", "```text", help_text(words), "```", ""]
    return "\n".join(parts)


def _anchor(words: list[str]) -> str:
    """GitHub's heading anchor of ``## `twin WORDS```."""
    return "-".join(["twin", *words]).lower()


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check``, compare) ``docs/cli.md``; the exit status."""
    args = sys.argv[1:] if argv is None else argv
    text = reference_markdown()
    if "--check" in args:
        same = REFERENCE.is_file() and REFERENCE.read_text() == text
        state = "up to date" if same else "out of date: run python -m twin.cli.reference"
        print(f"{REFERENCE}: {state}")
        return 0 if same else 1
    from twin.fileio import atomic_text

    atomic_text(REFERENCE, text)
    print(f"wrote {REFERENCE} ({len(command_paths())} commands)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
