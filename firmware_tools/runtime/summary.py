"""What a run reports: its summary and its exit code."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from firmware_tools.model.engine import EngineEvent
from firmware_tools.model.events import event_spec

#: Exit codes of ``run``: 0 a complete run, or a controlled stop, with every servo's exit
#: from motor mode acknowledged; 3 a safety stop (a fault, a signal, a send error, a host
#: stall: damping, then motor mode off); 4 the pre-flight refused (nothing moved, servos
#: limp); 5 a run that would have been 0 but some servo did not acknowledge its exit
#: from motor mode (it may still hold torque: check the robot; after a safety stop the
#: code stays 3 and the summary names those servos). 2 (a bad option or file) comes from
#: the CLI.
EXIT_OK, EXIT_FAULT, EXIT_PREFLIGHT, EXIT_UNACKED = 0, 3, 4, 5

#: How many servos a folded warning names before "…".
FOLD_NAMES = 4


class ServoWarning(str):
    """A judged warning about one servo: its text, plus what it says (``what``, shared by
    every servo the same thing happened to), this servo's part (``detail``, e.g. "FL q1
    after 3"), and what the worst of them means (``tail``, a format string of ``rank``):
    the summary folds the warnings of one ``what`` into one line (:func:`fold_warnings`)."""

    what: str
    detail: str
    tail: str
    rank: float
    joint: int

    def __new__(cls, text: str, what: str, detail: str, tail: str = "",
                rank: float = 0.0, joint: int = 0) -> ServoWarning:
        self = super().__new__(cls, text)
        self.what, self.detail, self.tail, self.rank = what, detail, tail, rank
        self.joint = joint
        return self


def fold_warnings(warnings: Iterable[str]) -> list[str]:
    """The warnings as the summary shows them: those of one servo each stay as they are,
    those of one kind on several servos become one line with a count, e.g. "answered
    again after missing replies: 12 servos (FL q1 after 3, FL q2 after 4, …): their
    replies may be up to 5 periods late"; in the order each kind first came."""
    groups: dict[str, list[ServoWarning]] = {}
    order: list[str | list[ServoWarning]] = []
    for w in warnings:
        if isinstance(w, ServoWarning):
            if w.what not in groups:
                groups[w.what] = []
                order.append(groups[w.what])
            groups[w.what].append(w)
        else:
            order.append(w)
    out = []
    for item in order:
        if isinstance(item, str):
            out.append(item)
            continue
        if len(item) == 1:
            out.append(str(item[0]))
            continue
        names = ", ".join(w.detail for w in sorted(item, key=lambda w: w.joint)[:FOLD_NAMES])
        more = ", …" if len(item) > FOLD_NAMES else ""
        worst = max(item, key=lambda w: w.rank)
        tail = f": {worst.tail.format(rank=worst.rank)}" if worst.tail else ""
        out.append(f"{item[0].what}: {len(item)} servos ({names}{more}){tail}")
    return out


@dataclass(frozen=True)
class Judged:
    """One whole-run figure judged at the end of a run against its thresholds."""

    what: str  # "missed replies"
    fraction: float  # of the run
    warn: float  # a warning above this fraction ...
    fault: float  # ... a fault (exit 3) above this one
    note: str = ""  # where the fault threshold comes from, when it is not the robot's

    @property
    def level(self) -> str:
        return "fault" if self.fraction > self.fault else \
            "warning" if self.fraction > self.warn else "ok"

    def describe(self) -> str:
        note = f": {self.note}" if self.note else ""
        return (f"{self.what} {self.fraction:.1%} (warning >{self.warn:.0%}, fault "
                f">{self.fault:.0%}{note})")


@dataclass
class RunSummary:
    gait: str
    event: str
    cycles: int = 0
    gait_time: float = 0.0  # s running the gait
    total_time: float = 0.0
    ticks: int = 0
    achieved_rate: float = 0.0
    overruns: int = 0
    max_tracking_error: float = 0.0  # rad
    travel_per_cycle: float = 0.0  # m or rad
    faults: list[str] = field(default_factory=list)
    stop: str = ""  # how it ended
    exit_code: int = EXIT_OK
    events: list[tuple[int, EngineEvent]] = field(default_factory=list)  # (gait tick, event)
    missed_replies: int = 0
    warnings: list[str] = field(default_factory=list)  # judged, not faults: the run went on
    unacknowledged: list[int] = field(default_factory=list)  # joints not confirmed limp
    #: The whole-run figures as the end of the run judged them (missed replies, overruns);
    #: empty when the run was not judged (a safety stop, a refused pre-flight).
    judged: list[Judged] = field(default_factory=list)
    track_limit: tuple[float, float] | None = None  # (rad, s): the tracking fault's bound

    def fail(self, code: int) -> None:
        """Raise the exit code to ``code``. A safety stop (3) stays 3 when an exit is also
        unacknowledged (the summary names the servos); 5 replaces only a run that would
        otherwise have been a success (0)."""
        if code == EXIT_UNACKED:
            if self.exit_code == EXIT_OK:
                self.exit_code = EXIT_UNACKED
        elif self.exit_code in (EXIT_OK, EXIT_UNACKED) and code != EXIT_OK:
            self.exit_code = code

    @property
    def estimate(self) -> float:
        """Estimated distance (m, sprint) or angle (rad, rotation) covered."""
        return self.travel_per_cycle * self.cycles

    def format(self) -> str:
        spec = event_spec(self.event)
        lines = [
            f"run of {self.gait!r} ({self.event}): {self.stop}",
            f"  cycles {self.cycles}, gait time {self.gait_time:.2f} s, "
            f"total {self.total_time:.2f} s",
            f"  estimated {spec.travel_name} {self.estimate:.3f} {spec.travel_unit} "
            f"({self.travel_per_cycle:.4f} {spec.travel_unit} per cycle)",
            f"  achieved rate {self.achieved_rate:.1f} Hz over {self.ticks} ticks, "
            f"{self.overruns} overruns, {self.missed_replies} missed replies",
            f"  largest tracking error {self.max_tracking_error * 1000:.1f} mrad",
            f"  faults: {', '.join(self.faults) if self.faults else 'none'}",
        ]
        warnings = fold_warnings(self.warnings)
        if warnings:
            lines.append(f"  warnings ({len(warnings)}):")
            lines += [f"    {w}" for w in warnings]
        lines.append(self.verdict())
        return "\n".join(lines)

    def verdict(self) -> str:
        """The run's verdict in one line, derived from its exit code and the thresholds
        that set it: PASS (0, within every threshold), PASS WITH WARNINGS (0), FAULT (3),
        REFUSED (4, the pre-flight: nothing moved), CHECK THE ROBOT (5)."""
        code = self.exit_code
        figures = [j.describe() for j in self.judged]
        if self.track_limit is not None:
            tol, t = self.track_limit
            figures.append(f"largest tracking error {self.max_tracking_error * 1000:.0f} mrad "
                           f"(fault >{tol * 1000:.0f} mrad for {t:g} s)")
        if code == EXIT_PREFLIGHT:
            word, why = "REFUSED", f"pre-flight: {self.faults[0] if self.faults else self.stop}" \
                "; nothing moved"
        elif code == EXIT_FAULT:
            first = next((f for f in self.faults if any(f.startswith(j.what)
                                                         for j in self.judged)), None)
            first = first or (self.faults[0] if self.faults else self.stop)
            more = len(self.faults) - 1
            word, why = "FAULT", first + (f" (and {more} more)" if more > 0 else "")
            figures = []  # the fault is the verdict; the figures are above
        elif code == EXIT_UNACKED:
            word = "CHECK THE ROBOT"
            why = next((f for f in self.faults if "acknowledgement" in f), self.stop)
            figures = []
        else:
            n = len(fold_warnings(self.warnings))
            word = "PASS WITH WARNINGS" if n else "PASS"
            why = f"{n} warning{'s' if n > 1 else ''}" if n else ""
        text = "; ".join(x for x in (why, ", ".join(figures)) if x)
        return f"verdict: {word} (exit {code})" + (f": {text}" if text else "")
