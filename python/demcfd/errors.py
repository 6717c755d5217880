"""The exceptions demcfd raises. Every one derives from :class:`DemcfdError`:

* :class:`InputError` (also a ``ValueError``): a value outside its allowed range; the message
  names the field and the range;
* :class:`TimeStepError` (an :class:`InputError`): the time step exceeds the stability limit
  of the contact law; the message gives the critical value and the contact time;
* :class:`StabilityError` (also a ``RuntimeError``): a run went unstable; the message names
  the step, the stage and the particle or cell.

They are defined once, in the compiled engine (``rust/python/src/errors.rs``), which raises
them from its own errors; the Python layer raises the same classes.
"""

from __future__ import annotations

from ._core import DemcfdError, InputError, StabilityError, TimeStepError

__all__ = ["DemcfdError", "InputError", "StabilityError", "TimeStepError"]
