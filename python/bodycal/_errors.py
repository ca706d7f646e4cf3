"""The exception and warning classes of bodycal.

Every error bodycal raises is a :class:`BodycalError`; each class also
derives from the builtin a caller would naturally catch::

    BodycalError(Exception)
    ├── InvalidInputError(BodycalError, ValueError)   options, arguments, subject files
    │   ├── InvalidTakeError                          take files and arrays: shape, dtype, labels, fps
    │   ├── TemplateError                             skeleton templates
    │   └── InvalidBvhError                           BVH motions given to simulate
    ├── BodycalIOError(BodycalError, OSError)         reading or writing failed
    │   └── MissingFileError(BodycalIOError, FileNotFoundError)
    └── InternalError(BodycalError, RuntimeError)     a bug, including any Rust panic

    BodycalWarning(UserWarning)                       findings that do not stop the work
    └── NotConvergedWarning                           frames that reached the relaxation step cap

The native module maps the core's one error enum onto these classes with an
exhaustive match (``crates/bodycal-py/src/errors.rs``).
"""

from __future__ import annotations

__all__ = [
    "BodycalError",
    "InvalidInputError",
    "InvalidTakeError",
    "TemplateError",
    "InvalidBvhError",
    "BodycalIOError",
    "MissingFileError",
    "InternalError",
    "BodycalWarning",
    "NotConvergedWarning",
]


class BodycalError(Exception):
    """Base class of every error raised by bodycal."""


class InvalidInputError(BodycalError, ValueError):
    """An argument, option or subject file that does not fit (bad value, out of range)."""


class InvalidTakeError(InvalidInputError):
    """A take that cannot be used.

    Raised for take files (the message names ``file:line``) and for take
    arrays: a wrong shape (``positions: expected (frames, sensors, 3), got
    (10, 4)``), a dtype that is not a real number, mismatched sensor labels,
    a frame rate that is not a positive number, a sensor missing in every
    frame, or a sensor the template does not know.
    """


class TemplateError(InvalidInputError):
    """A skeleton template that cannot be used; the message names ``file:line``."""


class InvalidBvhError(InvalidInputError):
    """A BVH motion that cannot be read or has an unknown skeleton (simulation input)."""


class BodycalIOError(BodycalError, OSError):
    """Reading or writing a file failed; ``errno``, ``strerror`` and ``filename`` are set when known."""


class MissingFileError(BodycalIOError, FileNotFoundError):
    """A file that does not exist (``except FileNotFoundError`` catches it)."""


class InternalError(BodycalError, RuntimeError):
    """A bug in bodycal: something the code believed impossible, or a Rust panic.

    A panic never crosses into Python as a crash or as pyo3's
    ``PanicException``; please report the message.
    """


class BodycalWarning(UserWarning):
    """A finding that does not stop the work.

    Quaternions far from unit norm or rotation matrices that are not rotations
    (those samples are treated as missing), positions that do not look like
    metres of a human body, joints placed by rules rather than data.
    """


class NotConvergedWarning(BodycalWarning):
    """Frames whose relaxation reached the step cap (``steps``) before the tolerance."""
