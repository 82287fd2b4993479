"""The ``udv`` commands that the README and docs/ show hold to the CLI's own parser, so a
renamed or removed flag cannot leave the documentation behind, and the README's *Commands*
block names every subcommand and every option there is.

A code block is a line indented by four spaces; a command in it starts with ``udv`` or
``.venv/bin/udv`` (after environment assignments such as ``UDV_PROFILE_DIR=/tmp/p``), and goes
on over the indented lines below it that start with ``[`` or ``--``. A shell comment, or an
operator joining commands (``&&``, ``;``, ``&``, `` | ``), or a description after three spaces
ends it. A command with optional
parts, alternatives or ellipses (``[--seed N]``, ``{pid,fuzzy-pid}``, ``A | B``, ``T ...``) is a
synopsis: each option it names must be one of its subcommand's, and a ``{...}`` list must be
the option's choices; any other command must parse as written.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import re
import shlex
from pathlib import Path

import pytest

from udv_supervisor.cli import build_parser

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
_START = re.compile(r"^(?:[A-Z_]+=\S+\s+)*(?:\.venv/bin/)?udv\s+(.*)$")
#: What ends a command: a comment, a shell operator ("A | --b" is a synopsis's alternative, not a
#: pipe), or three spaces before a word (the description after a synopsis in a docstring).
_END = re.compile(r"\s+#|&&|;|\s&(?:\s|$)|\s\|\s(?!-)|\s{3,}(?=[a-z])")
_OPTION = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")
_CHOICES = re.compile(r"(--[a-z][a-z0-9-]*)\s+\{([^}]*)\}")


def commands(text: str, indent: str = "    ") -> list[tuple[int, str]]:
    """(line number, the arguments after ``udv``) of every command in ``text``'s code blocks
    (lines indented by ``indent`` or more)."""
    out: list[tuple[int, str]] = []
    open_ = False
    for number, line in enumerate(text.splitlines(), 1):
        code = line.startswith(indent)
        s = line.strip()
        m = _START.match(s) if code else None
        if m is not None:
            out.append((number, _END.split(m.group(1))[0].strip()))
            open_ = True
        elif code and open_ and s.startswith(("[", "--")):
            out[-1] = (out[-1][0], f"{out[-1][1]} {_END.split(s)[0].strip()}")
        else:
            open_ = False
    return out


def is_synopsis(args: str) -> bool:
    return any(c in args for c in "[{|") or "..." in args


def subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def options(sub: argparse.ArgumentParser) -> dict[str, argparse.Action]:
    return {o: a for a in sub._actions for o in a.option_strings if o not in ("-h", "--help")}


def synopsis_errors(args: str, parser: argparse.ArgumentParser) -> list[str]:
    """What in the synopsis ``udv ARGS`` its subcommand does not have."""
    name = args.split()[0]
    sub = subparsers(parser).get(name)
    if sub is None:
        return [f"no subcommand {name!r}"]
    have = options(sub)
    errors = [f"{name}: no option {o}" for o in _OPTION.findall(args) if o not in have]
    for opt, listed in _CHOICES.findall(args):
        choices = getattr(have.get(opt), "choices", None)
        if choices is not None and set(listed.split(",")) != set(choices):
            errors.append(f"{name} {opt}: {{{listed}}} where the choices are {sorted(choices)}")
    return errors


def parse_error(args: str, parser: argparse.ArgumentParser) -> str | None:
    """argparse's complaint about ``udv ARGS``, or None when it parses."""
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err):
            parser.parse_args(shlex.split(args))
    except SystemExit:
        return err.getvalue().strip().splitlines()[-1] if err.getvalue().strip() else "exit"
    return None


def problems(text: str, parser: argparse.ArgumentParser, indent: str = "    ") -> list[str]:
    out = []
    for number, args in commands(text, indent):
        if is_synopsis(args):
            out += [f"{number}: {e}" for e in synopsis_errors(args, parser)]
        elif (why := parse_error(args, parser)) is not None:
            out.append(f"{number}: udv {args}: {why}")
    return out


def commands_block(readme: str) -> list[str]:
    """The commands of the code block under the README's *Commands* heading."""
    section = readme.split("\n## Commands\n", 1)[1].split("\n## ", 1)[0]
    block = section.lstrip("\n").split("\n\n", 1)[0]
    return [a for _, a in commands(block)]


@pytest.fixture(scope="module")
def parser() -> argparse.ArgumentParser:
    return build_parser()


def test_the_extraction_finds_commands_and_ends_them():
    text = ("text `udv launch` inline is not a command\n"
            "    .venv/bin/udv report bags/x --out bags/x.report   # a comment\n"
            "    udv launch mission --compose --no-record --duration 10 &\n"
            "    UDV_PROFILE_DIR=/tmp/p udv launch walk && ls /tmp/p\n"
            "    udv soak --minutes M [--seed N]\n"
            "             [--keep DIR]   # a continuation\n"
            "    python -m udv_supervisor.bench\n"
            "             [--not-udv]\n")
    assert commands(text) == [(2, "report bags/x --out bags/x.report"),
                              (3, "launch mission --compose --no-record --duration 10"),
                              (4, "launch walk"),
                              (5, "soak --minutes M [--seed N] [--keep DIR]")]


def test_a_wrong_command_is_caught(parser):
    assert problems("    udv launch mission --no-such-flag\n", parser)
    assert problems("    udv levels train --samples 100000\n", parser)  # --out is required
    assert not problems("    udv levels train --samples 100000 --out levels.json\n", parser)
    assert problems("    udv soak --minutes M [--no-such-flag]\n", parser)
    assert problems("    udv launch S [--transport {shm,udp,tcp}]\n", parser)
    assert problems("    udv no-such-command [--x]\n", parser)
    assert not problems("    udv launch S [--compose | --single-process] [--transport {udp,shm}]\n", parser)


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: p.name)
def test_every_documented_command_holds_to_the_parser(doc: Path, parser):
    found = problems(doc.read_text(), parser)
    assert not found, "\n".join(f"{doc.name}:{p}" for p in found)


def test_the_cli_docstring_synopsis_holds_to_the_parser(parser):
    from udv_supervisor import cli

    assert len(commands(cli.__doc__, "  ")) >= 15
    found = problems(cli.__doc__, parser, "  ")
    assert not found, "\n".join(f"udv_supervisor/cli.py docstring line {p}" for p in found)


def test_the_readme_shows_commands(parser):
    found = commands((ROOT / "README.md").read_text())
    assert len(found) >= 30
    assert sum(not is_synopsis(a) for _, a in found) >= 20  # commands parsed as written


def test_the_commands_block_names_every_subcommand_and_option(parser):
    block = commands_block((ROOT / "README.md").read_text())
    named: dict[str, set[str]] = {}
    for args in block:
        named.setdefault(args.split()[0], set()).update(_OPTION.findall(args))
    subs = subparsers(parser)
    assert set(named) == set(subs), "subcommands missing from the README's Commands block"
    missing = {name: sorted(set(options(sub)) - named[name]) for name, sub in subs.items()}
    assert not {k: v for k, v in missing.items() if v}, f"options missing from the Commands block: {missing}"
