"""Every option and positional argument of every pixelds sub-command says what it is in --help."""

from __future__ import annotations

import argparse

import pytest

from pixelds.cli.main import COMMANDS, build_parser


@pytest.mark.parametrize("command", list(COMMANDS))
def test_every_argument_has_help(command):
    parser = build_parser(command)
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = [
        "/".join(a.option_strings) or a.dest
        for a in sub.choices[command]._actions
        if not isinstance(a, argparse._HelpAction) and not (a.help or "").strip()
    ]
    assert not missing, f"pixelds {command}: no help for {', '.join(missing)}"
    text = sub.choices[command].format_help()  # every %(default)s in them formats
    assert "``" not in text  # docstrings' reST literals read as plain text
