"""Consistency found by a new user (issue 19, section 7): one behaviour where two differed.

Each test here failed on the code before the change it checks.
"""

import re

import pytest

#: command -> (its main, the sub-commands its --help must list)
HELP_COMMANDS = {
    "python -m bondgraph": ("bondgraph.cli", ["check", "library", "equations", "draw"]),
    "python -m inversion": ("inversion.cli", ["report", "codegen"]),
    "python -m pneumatic_case": ("pneumatic_case.__main__", ["sizing", "robustness"]),
}


def _help_text(module_name, capsys):
    import importlib

    module = importlib.import_module(module_name)
    run = getattr(module, "main", None) or module._dispatch
    assert run(["--help"]) == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("command", sorted(HELP_COMMANDS))
def test_help_lists_every_subcommand_in_a_commands_section(command, capsys):
    module_name, names = HELP_COMMANDS[command]
    text = _help_text(module_name, capsys)
    section = text[text.index("\ncommands:\n"):]
    for name in names:
        assert re.search(rf"^ +{name}(  |$)", section, re.M), (command, name, section)
        # and each sub-command answers --help itself
        import importlib

        module = importlib.import_module(module_name)
        run = getattr(module, "main", None) or module._dispatch
        assert run([name, "--help"]) == 0
        assert f" {name}" in capsys.readouterr().out.splitlines()[0]
