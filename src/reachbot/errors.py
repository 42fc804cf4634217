"""Exceptions that the command line turns into one-line messages and exit codes."""

from __future__ import annotations


class FieldError(ValueError):
    """A value that cannot be used, named by where it came from: ``"field: reason"``.

    Parameters
    ----------
    field : str
        What named the value (a scenario field, an argument or option); ``""`` for the input as a
        whole.
    reason : str
        What is wrong, in one line.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}" if field else reason)


class ScenarioError(FieldError):
    """A scenario that is malformed or physically impossible.

    ``field`` is the dotted path of the offending field, e.g. ``"robot.body_mass"`` or
    ``"waypoint[3].body"``; ``""`` for the file as a whole.
    """


class RunFailure(RuntimeError):
    """A simulation that diverged, timed out or left the robot's workspace.

    The result of the run is attached so that callers can still save and inspect it.
    """

    def __init__(self, message: str, result=None):
        self.result = result
        super().__init__(message)


class OutputError(ValueError):
    """An output place (run folder, study folder, report folder, output file) that cannot or
    must not be written.

    Raised before anything is computed when the place is checked, and by the writers
    (``SimulationResult.save`` and friends) for a bad place or a failed write.

    Parameters
    ----------
    field : str
        What named the place: the command-line option (``"--out"``) or the argument
        (``"out"``).
    path : str
        The place as given.
    reason : str
        What is wrong, in one line.
    """

    def __init__(self, field: str, path, reason: str):
        self.field = field
        self.path = str(path)
        self.reason = reason
        where = f"{field}: {self.path!r}" if field else repr(self.path)
        super().__init__(f"{where} {reason}")


class MissingExtra(ImportError):
    """An optional dependency that is not installed, with the extra that installs it
    (:mod:`reachbot.extras`); the command line prints the message and exits 2.

    Parameters
    ----------
    module : str
        The top-level module that could not be imported (``"mujoco"``).
    extra : str
        The extra of ``pyproject.toml`` that installs it (``"mujoco"``).
    """

    def __init__(self, module: str, extra: str):
        self.module = module
        self.extra = extra
        super().__init__(f"{module} is not installed: install the {extra!r} extra, "
                         f"pip install 'reachbot[{extra}]' (or 'reachbot[all]')", name=module)


class Terminated(BaseException):
    """SIGTERM arrived (the command line turns SIGTERM into this exception, so that the
    ``finally`` blocks of the writers remove their temporary files, and exits 143).

    A ``BaseException`` like :class:`KeyboardInterrupt`: ``except Exception`` does not stop it.
    """

    def __init__(self, signum: int = 15):
        self.signum = signum
        super().__init__("terminated")


class InputError(FieldError):
    """A bad argument or option of a function or command that is not a scenario field
    (``field``: the argument or option, e.g. ``"kind"`` or ``"--grid"``)."""


class LimitError(InputError):
    """A request past one of the stated size limits of :mod:`reachbot.scenario.limits` (grid
    cells, campaign runs, ...); scenario fields past a limit raise :class:`ScenarioError`."""
