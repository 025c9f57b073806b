"""Typed errors of phri.

Every error subclasses :class:`PhriError` and a builtin (``ValueError`` or
``OSError``), so callers can catch either.  Messages are built before raising
and name the file, the stream and the value that was wrong.  The CLI turns
``PhriError`` into one ``error: ...`` line and exit status 2.
"""

from __future__ import annotations

__all__ = [
    "ConfigError",
    "EstimationError",
    "ExcitationError",
    "FormatError",
    "FrameError",
    "MissingStreamError",
    "OutputExistsError",
    "PhriError",
    "PreprocessError",
    "RecordingError",
    "StudyError",
]


class PhriError(Exception):
    """Base class of all phri errors: bad input the user can fix."""


class ConfigError(PhriError, ValueError):
    """A configuration file or option is invalid."""


class RecordingError(PhriError, ValueError):
    """A recording cannot be read or its content is implausible."""


class FormatError(RecordingError):
    """The format of a path is not recognised or not supported."""


class MissingStreamError(RecordingError):
    """A required stream (topic, column, body) is not in the recording."""


class FrameError(PhriError, ValueError):
    """Arrays with the wrong shape, frame or rotation."""


class PreprocessError(PhriError, ValueError):
    """Streams cannot be filtered or aligned (gaps, no overlap, ...)."""


class EstimationError(PhriError, ValueError):
    """The estimation problem is ill-posed (too few samples, singular)."""


class ExcitationError(EstimationError):
    """The recording does not excite the parameters that were asked for."""


class StudyError(PhriError, ValueError):
    """A study manifest or its trials are invalid."""


class OutputExistsError(PhriError, OSError):
    """An output exists and ``force`` was not given."""
