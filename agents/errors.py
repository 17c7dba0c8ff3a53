"""The errors the agents raise for things a user can cause, importable
without the ``agents`` extra (a command line catches them to print one
line instead of a traceback)."""

from __future__ import annotations

__all__ = ["AgentLoadError", "ChecksumError", "HyperparamsError", "RunDirError", "TrainingInterrupted",
           "USER_ERRORS"]


class AgentLoadError(RuntimeError):
    """A model, normalisation or manifest file is missing, corrupt, unverified
    or made for another observation/action space."""


class ChecksumError(RuntimeError):
    """A file does not match the SHA-256 checksum recorded for it, or is not listed."""


class HyperparamsError(ValueError):
    """A hyperparameter file is missing, unreadable or holds something other than data."""


class RunDirError(RuntimeError):
    """The output directory cannot be used as asked (another run, not a run, nothing to resume)."""


class TrainingInterrupted(KeyboardInterrupt):
    """Training was stopped by Ctrl-C or SIGTERM; ``str()`` says where it stopped and how to resume."""


#: Everything above but the interrupt: one line, exit status 2.
USER_ERRORS = (AgentLoadError, ChecksumError, HyperparamsError, RunDirError)
