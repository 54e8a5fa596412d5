"""The project's own exception types: every user-facing failure is one of these."""


class ShearjamError(Exception):
    """Base class of every error shearjam raises on purpose."""


class ConfigError(ShearjamError, ValueError):
    """A parameter is missing, of the wrong type or outside its allowed range."""


class BlowUpError(ShearjamError, RuntimeError):
    """The dynamics became unphysical (NaN/inf, huge overlaps, runaway temperature)."""


class StoreError(ShearjamError, RuntimeError):
    """A result store is locked, unreadable or inconsistent."""


class Interrupted(ShearjamError):
    """A run was stopped by a signal after writing a checkpoint."""

    def __init__(self, message: str, checkpoint: str | None = None):
        super().__init__(message)
        self.checkpoint = checkpoint
