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


class DamagedFileError(ShearjamError):
    """A file shearjam wrote earlier cannot be read back (truncated, garbled, of another
    kind); the message names the file and what to do."""

    def __init__(self, message: str, path: str | None = None):
        super().__init__(message)
        self.path = path


class RunDirError(ShearjamError):
    """An output directory cannot be used: not writable, a file, someone else's data, or in
    use by another run."""
