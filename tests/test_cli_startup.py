"""The command line starts fast: ``--help`` imports no subcommand, a command only its own."""

from __future__ import annotations

import subprocess
import sys

from firmware_tools.cli import COMMANDS, build_parser


def modules_after(argv: list[str]) -> set[str]:
    code = ("import sys\nfrom firmware_tools.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print(' '.join(sorted(sys.modules)))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=120)
    return set(res.stdout.split())


def test_help_imports_no_subcommand_and_no_numpy():
    mods = modules_after(["--help"])
    assert "firmware_tools.cli" in mods
    # _signals is main's own (signal handling from the first moment), importing nothing heavy
    own = mods - {"firmware_tools.cli._signals"}
    assert not any(m.startswith("firmware_tools.cli.") for m in own)
    assert "numpy" not in mods and "numba" not in mods


def test_a_command_imports_only_its_own_module():
    mods = modules_after(["robot", "--help"])
    assert {m for m in mods if m.startswith("firmware_tools.cli.")} == {
        "firmware_tools.cli.robot", "firmware_tools.cli._signals"}
    assert "numba" not in modules_after(["physics", "--help"])  # physics never compiles


def test_every_command_is_listed_with_its_modules_help():
    parser = build_parser()  # every module, in full
    sub = next(a for a in parser._actions if a.dest == "command")
    assert set(sub.choices) == set(COMMANDS)
    helps = {a.dest: a.help for a in sub._choices_actions}
    assert helps == COMMANDS
