"""Exceptions that the command line reports as one-line errors."""


class SlampilotError(Exception):
    """A problem with the user's input; the CLI prints it on one line and exits non-zero."""

    exit_code = 2


class ConfigError(SlampilotError):
    """An unknown key, a wrong type or an impossible value in a config."""


class DataError(SlampilotError):
    """A missing, empty or malformed data file."""


class PolicyFileError(SlampilotError):
    """A policy or checkpoint file that is truncated, tampered with or not ours."""


class WorkerLostError(SlampilotError):
    """A worker process ended before its task did: killed by a signal (the system's
    out-of-memory killer, a user) or crashed.  Not the user's input: exit status 1."""

    exit_code = 1


class ArgumentError(SlampilotError):
    """A bad value of a named parameter of a library call.

    The message names the parameter (``param``); the command line shows the flag that set it
    instead.
    """

    def __init__(self, param: str, detail: str, others: tuple[str, ...] = ()):
        self.param = param
        self.others = tuple(others)
        self._template = detail
        self.detail = self.detail_with({})
        super().__init__(f"{param}: {self.detail}")

    def detail_with(self, names) -> str:
        """The detail with every other parameter it names (``{0}``, ``{1}``... in the text, in
        the order of ``others``) written as ``names`` gives it: the command line passes its
        flags, so "also the output of --json" rather than of the parameter ``json``."""
        if not self.others:
            return self._template
        return self._template.format(*(names.get(o, o) for o in self.others))


class InputError(SlampilotError, ValueError):
    """A bad value given to a library call that raised :class:`ValueError` before (policies'
    construction and decisions): a slampilot error, so the command line reports it on one
    line, and still a ``ValueError`` for the callers that catch one."""
