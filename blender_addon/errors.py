"""The add-on's one error base class: errors a user can cause with inputs (no bpy needed).

Operators turn a :class:`MANOError` (and the core's ``ModelFormatError``, ``OSError``) into
``self.report({'ERROR'}, ...)``; anything else is a bug and propagates.
"""


class MANOError(ValueError):
    """A domain error of the MANO add-on; the message says what to fix."""


class HandError(MANOError):
    """An object is not a MANO hand, or parameters have the wrong size."""


class ExportError(MANOError):
    """An export could not be done; the message says why."""
