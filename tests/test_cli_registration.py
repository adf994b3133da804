"""One registration convention for `cdf` command modules (cdf_cli/commands.py).

Every cdf_cli/*_commands.py module is named in main.COMMAND_MODULES and
exposes exactly one registration function, `register(cli)`; every command it
adds is listed in docs/commands.md.
"""

from __future__ import annotations

import argparse
import importlib
import inspect
from pathlib import Path

from cdf_cli import main

REPO = Path(__file__).resolve().parent.parent


def _commands(parser: argparse.ArgumentParser, path: str) -> list[str]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                inner = _commands(sub, f"{path} {name}")
                out += inner or [f"{path} {name}"]
    return out


def test_every_command_module_is_registered_one_way():
    files = sorted(p.stem for p in (REPO / "cdf_cli").glob("*_commands.py"))
    assert sorted(m.__name__.rsplit(".", 1)[1] for m in main.COMMAND_MODULES) == files
    for name in files:
        module = importlib.import_module(f"cdf_cli.{name}")
        public = [n for n, f in inspect.getmembers(module, inspect.isfunction)
                  if n.startswith("register") and f.__module__ == module.__name__]
        assert public == ["register"], f"{name}: {public}"
        assert list(inspect.signature(module.register).parameters) in (["cli"], ["sub"]), name


def test_every_command_is_documented():
    commands = _commands(main.build_parser(), "cdf")
    assert {"cdf emulate hand", "cdf calibrate cable", "cdf hand", "cdf sim"} <= set(commands)
    doc = (REPO / "docs" / "commands.md").read_text()
    assert [c for c in commands if f"`{c}" not in doc] == []
