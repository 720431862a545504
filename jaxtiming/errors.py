"""Exceptions raised at the host boundary.  All are ``ValueError`` subclasses
with a one-line message a user can act on."""

from __future__ import annotations

__all__ = ["JaxtimingError", "ParseError", "ModelError", "FitError", "DegenerateFitError",
           "NoiseError"]


class JaxtimingError(ValueError):
    """Base class of every error jaxtiming raises on purpose."""


class ParseError(JaxtimingError):
    """A par or tim file (or another input file) could not be read.

    The message is ``"<file>:<line>: <reason>"`` (line omitted when it does not apply).
    """

    def __init__(self, reason: str, file: str | None = None, line: int | None = None):
        self.reason = reason
        self.file = None if file is None else str(file)
        self.line = line
        where = ""
        if self.file is not None:
            where = self.file + (f":{line}" if line is not None else "") + ": "
        super().__init__(where + reason)


class ModelError(JaxtimingError):
    """A timing model cannot be built from the given parameters (missing or impossible values)."""


class FitError(JaxtimingError):
    """A fit cannot be carried out."""


class DegenerateFitError(FitError):
    """The normalised design matrix is (numerically) singular; the message names the parameters
    of the null direction."""


class NoiseError(JaxtimingError):
    """A noise model cannot be built or used: an impossible value (negative EFAC, ECORR), a term
    that applies to nothing where that is an error, or a covariance that is not positive
    definite.  The message names the key (with its file and line, or JSON key) or the pulsar."""
