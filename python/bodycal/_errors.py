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
    ├── ReadingWarning                                samples or markers treated as missing, file notes
    ├── UnitsWarning                                  positions that do not look like the units
    ├── MissingDataWarning                            a sensor missing in much of the take
    ├── IgnoredSensorWarning                          sensors the subject does not know
    ├── UnexercisedJointWarning                       a joint the take did not move enough
    ├── BentChainWarning                              an unsensored chain bent in most frames
    ├── SoftTissueWarning                             the soft-tissue refit refused
    ├── PlacementWarning                              a joint placed without the data it needs
    ├── MisfitWarning                                 a take that does not fit its subject
    └── NotConvergedWarning                           frames that reached the relaxation step cap

Every warning carries ``kind`` (the core's name, e.g. ``"unexercised_joint"``),
``joint`` and ``sensor`` (or None): ``warnings.catch_warnings(record=True)``
gives them, and ``warnings.simplefilter("ignore", bodycal.BentChainWarning)``
silences one kind.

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
    "ReadingWarning",
    "UnitsWarning",
    "MissingDataWarning",
    "IgnoredSensorWarning",
    "UnexercisedJointWarning",
    "BentChainWarning",
    "SoftTissueWarning",
    "PlacementWarning",
    "MisfitWarning",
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

    Attributes
    ----------
    kind : str or None
        What it is about (``"reading"``, ``"units"``, ``"missing_data"``,
        ``"ignored_sensor"``, ``"unexercised_joint"``, ``"bent_chain"``,
        ``"soft_tissue"``, ``"placement"``, ``"misfit"``, ``"not_converged"``).
    joint, sensor : str or None
        The joint or sensor it concerns (several sensors comma-separated).
    """

    kind: str | None = None

    def __init__(self, message: str = "", *, joint: str | None = None, sensor: str | None = None):
        super().__init__(message)
        self.joint = joint
        self.sensor = sensor


class ReadingWarning(BodycalWarning):
    """Samples or markers treated as missing while reading, or a file's labels or units."""

    kind = "reading"


class UnitsWarning(BodycalWarning):
    """Positions that do not look like the declared units.

    A take whose body spans less than 0.5 m or more than 3 m in its units is
    refused by :func:`bodycal.calibrate` and :func:`bodycal.solve` (an
    :class:`InvalidInputError` naming ``accept=["units"]``), not warned about.
    """

    kind = "units"


class MissingDataWarning(BodycalWarning):
    """A sensor missing in more than half the frames."""

    kind = "missing_data"


class IgnoredSensorWarning(BodycalWarning):
    """Sensors of the take that the subject's template does not know (ignored)."""

    kind = "ignored_sensor"


class UnexercisedJointWarning(BodycalWarning):
    """A joint the take did not move enough: placed by a rule, with advice."""

    kind = "unexercised_joint"


class BentChainWarning(BodycalWarning):
    """An unsensored chain (spine, neck) bent in most frames."""

    kind = "bent_chain"


class SoftTissueWarning(BodycalWarning):
    """The soft-tissue refit was refused for some or all sensors."""

    kind = "soft_tissue"


class PlacementWarning(BodycalWarning):
    """A joint placed without the data it needs (no prior, a missing sensor)."""

    kind = "placement"


class MisfitWarning(BodycalWarning):
    """A take that does not fit the subject it is solved with."""

    kind = "misfit"


class NotConvergedWarning(BodycalWarning):
    """Frames whose relaxation reached the step cap (``steps``) before the tolerance."""

    kind = "not_converged"


_BY_KIND = {c.kind: c for c in BodycalWarning.__subclasses__()}


def _warning(kind: str, message: str, joint: str | None, sensor: str | None) -> BodycalWarning:
    """The warning of the core's ``kind`` (used by the native module)."""
    return _BY_KIND.get(kind, BodycalWarning)(message, joint=joint, sensor=sensor)
