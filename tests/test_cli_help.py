"""Every help text keeps its literal brackets: rich markup must not eat "[rig]" or "[field]"."""

import re

import typer.main
from typer.testing import CliRunner

from zerog.cli import app

BRACKET = re.compile(r"\[[^\]\s]+\]")


def _commands(cmd, path=()):
    yield path, cmd
    for name, sub in getattr(cmd, "commands", {}).items():
        yield from _commands(sub, path + (name,))


def test_every_help_text_keeps_its_brackets():
    root = typer.main.get_command(app)
    runner = CliRunner()
    checked = 0
    for path, cmd in _commands(root):
        texts = [cmd.help or ""] + [getattr(p, "help", None) or "" for p in cmd.params]
        wanted = {m.replace("\\", "") for t in texts for m in BRACKET.findall(t.replace("\\[", "["))}
        wanted = {w for w in wanted if not w.startswith(("[red", "[yellow", "[bold", "[/"))}
        if not wanted:
            continue
        res = runner.invoke(app, [*path, "--help"], env={"COLUMNS": "250", "TERM": "dumb"})
        assert res.exit_code == 0, res.output
        flat = " ".join(res.output.replace("│", " ").split())
        for w in wanted:
            assert w in flat, (path, w, flat)
        checked += 1
    assert checked >= 1  # `zerog rig size` says "[rig]" at least
