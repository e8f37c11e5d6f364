"""User-facing errors: one line that names the file, field or joint and what is wrong.

The command line prints these without a traceback and exits non-zero; anything
else escaping is a bug and keeps its traceback.
"""


class UserError(Exception):
    """A mistake in the user's input (file, option, robot); printed as one line."""


class FileFormatError(UserError):
    """A file that cannot be read as what it claims to be; names the file and field."""

    def __init__(self, path: object, field: str | None, message: str) -> None:
        self.path = str(path) if path is not None else None
        self.field = field
        self.message = message
        where = self.path or "<input>"
        if field:
            where = f"{where}: {field}"
        super().__init__(f"{where}: {message}")


class IKError(UserError):
    """A point the leg cannot reach on the chosen branch (names leg, point, reason)."""

    def __init__(self, leg: str, point: object, reason: str) -> None:
        self.leg = leg
        self.point = point
        self.reason = reason
        try:
            pt = "(" + ", ".join(f"{float(v):.4f}" for v in point) + ") m"  # type: ignore[union-attr]
        except TypeError:
            pt = str(point)
        super().__init__(f"IK: leg {leg}, point {pt}: {reason}")


class OtherRobotWarning(UserWarning):
    """A file made for another robot, used on this one because what it depends on is the
    same (model/fingerprint.py). The command line prints each as one ``warning:`` line on
    stderr, once per command."""
