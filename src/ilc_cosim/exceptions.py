"""Exception and warning hierarchy of ilc-cosim.

Every error raised for bad user input derives from :class:`IlcError` and from the
built-in exception that fits (``ValueError``, ``RuntimeError``), so callers may catch
either.
"""

from __future__ import annotations

__all__ = [
    "IlcError",
    "ConfigError",
    "ModelError",
    "FmuError",
    "BuildError",
    "DivergenceError",
    "RegressionError",
    "FmuFailure",
    "OutputError",
    "RunInterrupted",
    "IlcWarning",
    "ConvergenceWarning",
    "InitialConditionWarning",
    "FmuWarning",
    "IdentificationWarning",
]


class IlcError(Exception):
    """Base class of every error raised by ilc-cosim."""


class ConfigError(IlcError, ValueError):
    """A configuration value, file or parameter is invalid."""


class ModelError(IlcError, ValueError):
    """A plant model definition is inconsistent."""


class FmuError(IlcError, RuntimeError):
    """An FMU could not be loaded, is unsuitable, or an FMI call failed."""


class FmuFailure(FmuError):
    """An FMU failed while running: an FMI call failed, it crashed, hung, called
    ``exit()`` or exceeded its memory limit (the CLI's exit code 3)."""


class OutputError(IlcError, OSError):
    """An output folder or file cannot be written (read-only, full disk, too small)."""


class BuildError(IlcError, RuntimeError):
    """Generating or compiling C code (an FMU or a compiled function) failed."""


class DivergenceError(IlcError, RuntimeError):
    """A learning run diverged (non-finite signals or error growth)."""


class RegressionError(IlcError, ValueError):
    """A regression baseline is missing or malformed."""


class RunInterrupted(KeyboardInterrupt):
    """The user interrupted a run (Ctrl-C); ``result`` holds the trials completed so far.

    Deliberately *not* an :class:`IlcError`: it derives from :class:`KeyboardInterrupt`
    so that no ``except Exception`` handler swallows an interruption.

    Parameters
    ----------
    result : object
        The partial :class:`~ilc_cosim.master.ExperimentResult` (laws with at least one
        completed trial; verdict status ``"interrupted"`` for the law that was running),
        or None if no trial completed.
    """

    def __init__(self, result: object = None) -> None:
        super().__init__("interrupted")
        self.result = result


class IlcWarning(UserWarning):
    """Base class of warnings issued by ilc-cosim."""


class ConvergenceWarning(IlcWarning):
    """A learning law did not converge, or convergence is not guaranteed."""


class InitialConditionWarning(IlcWarning):
    """The plant's initial state does not match the reference at t = 0."""


class ImplausibleInputWarning(IlcWarning):
    """The learned input grew to a size no real actuator of the plant would deliver."""
class FmuWarning(IlcWarning):
    """An FMU mapping is accepted but questionable (e.g. an output that is a local)."""


class IdentificationWarning(IlcWarning):
    """An identified plant is (near) zero or its error estimate is large."""
