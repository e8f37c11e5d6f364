"""A typed ``yes`` before a command moves a real robot (or changes a servo): one helper.

``servos zero`` asks it whatever the bus; ``run``, ``calibrate`` and ``servos jog`` ask it
on a real bus (anything but ``--bus virtual``: :func:`~firmware_tools.cli._bus.real_bus`),
after every file and option check and before the bus opens, so a refusal moves and sends
nothing. ``--yes`` skips the question; with no terminal on stdin and no ``--yes`` the
command refuses in one line (exit 2).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from firmware_tools.io.errors import UserError


def stdin_is_terminal(stream: object | None = None) -> bool:
    """Whether ``stream`` (default stdin) is a terminal a person can answer on; a closed or
    missing stdin is not."""
    stream = sys.stdin if stream is None else stream
    try:
        return stream is not None and bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        return False


def confirm(what: str, lines: Sequence[str], yes: bool, *, prompt: str,
            nothing: str = "nothing moved", option: str = "--yes",
            say: Callable[[str], None] | None = None) -> bool:
    """Show ``lines`` (what will happen) and ask for a typed ``yes``; True when it was
    typed (or ``yes``: the question skipped, the lines still shown).

    ``what`` names the command in the refusal ("run", "servos zero FL.q2"). With no
    terminal on stdin and no ``yes``, raises :class:`UserError` in one line: what is
    wrong, that ``nothing`` happened, and the option that goes on without asking. Any
    other answer (or the end of input) returns False: the caller says so and exits."""
    say = say or (lambda text: print(text, flush=True))
    if not yes and not stdin_is_terminal():
        raise UserError(f"{what}: no terminal to confirm on: {nothing}; add {option} to go on "
                        "without asking")
    for line in lines:
        say(line)
    if yes:
        return True
    try:
        answer = input(prompt)
    except EOFError:
        answer = ""
    return answer.strip() == "yes"
