"""The exceptions demcfd raises. Every one derives from :class:`DemcfdError`."""

from __future__ import annotations


class DemcfdError(Exception):
    """Base class of every error raised by demcfd."""


class InputError(DemcfdError, ValueError):
    """A value given by the user is outside its allowed range; the message names the
    field and the range."""


class TimeStepError(InputError):
    """The time step exceeds the stability limit of the contact law; the message gives the
    critical value and the contact time."""


class StabilityError(DemcfdError, RuntimeError):
    """A run went unstable; the message names the step, the stage and the particle."""
