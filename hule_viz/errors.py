"""The package's error classes: one base, and the parameter error every surface reports.

Every error that hule_viz raises on purpose derives from :class:`HuleVizError`, so a caller can
catch the tool's own refusals apart from bugs. :class:`ParamError` names the parameter and its
valid range; the command line turns it into exit status 2, the HTTP API into 422, the page into
a message beside the control. :class:`Unsupported` is a valid request that this kind of session
cannot carry out (the HTTP API: 409).
"""

from __future__ import annotations

__all__ = ["HuleVizError", "ParamError", "Unsupported"]


class HuleVizError(Exception):
    """Base class of the errors hule_viz raises on purpose (bad input, bad files, refusals)."""


class _Named(HuleVizError):
    """An error about one named thing: ``name``, and ``message`` saying what is wrong."""

    def __init__(self, name: str, message: str) -> None:
        super().__init__(f"{name}: {message}")
        self.name = name
        self.message = message

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        # picklable across the live loop's process boundary
        return (type(self), (self.name, self.message))


class ParamError(_Named, ValueError):
    """A parameter value is invalid; ``name`` is the parameter, the message gives the range."""


class Unsupported(_Named):
    """A valid request this kind of session cannot carry out (a headless session has no wall
    clock to scale and no device port, a port without a device cannot re-arm it); ``name`` is
    what it cannot do."""
