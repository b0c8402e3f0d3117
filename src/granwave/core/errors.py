"""granwave's exceptions and warnings: one base class, so that callers can catch them all.

:class:`InputError` is also a ``ValueError`` and :class:`SimulationError` a ``RuntimeError``, so code
written against the built-in classes keeps working.
"""

from __future__ import annotations


class GranwaveError(Exception):
    """Base class of every error granwave raises on purpose."""


class InputError(GranwaveError, ValueError):
    """A bad input: the message names the option (or file key) and what is allowed."""


class SimulationError(GranwaveError, RuntimeError):
    """A run that diverged or cannot be trusted."""


class GranwaveWarning(UserWarning):
    """Base class of granwave's warnings: ``warnings.simplefilter("ignore", gw.GranwaveWarning)``
    silences them all, a subclass one kind."""


class UnderResolvedWarning(GranwaveWarning):
    """A run whose time step or physics is near the limit of validity."""


class PlasticityWarning(GranwaveWarning):
    """A contact whose peak Hertz pressure passes the onset of yield: the elastic model no longer
    holds there (:mod:`granwave.model.yielding`). ``summary``: the worst contact's figures
    (:func:`granwave.model.yielding.yield_summary`; all contacts are in the result's attributes)."""

    def __init__(self, message: str = "", summary: dict | None = None):
        super().__init__(message)
        self.summary = dict(summary or {})


class as_flags:  # noqa: N801  (a context manager, used as ``with as_flags(...):``)
    """Speak in the user's words: an :class:`InputError` raised inside, whose message starts with
    an argument's name (``"cutoff: ..."``), is raised again naming the flag the user typed
    (``"--low-pass: ..."``). ``names`` maps the API's argument names to the flags."""

    def __init__(self, names: dict[str, str]):
        self.names = names

    def __enter__(self) -> as_flags:
        return self

    def __exit__(self, kind, error, tb) -> bool:
        if not isinstance(error, InputError) or not error.args:
            return False
        text = str(error.args[0])
        for name, flag in self.names.items():
            for sep in (": ", " "):
                if text.startswith(name + sep):
                    error.args = (flag + sep + text[len(name) + len(sep):], *error.args[1:])
                    return False
        return False


def show(value) -> str:
    """``repr`` of a value for a message, NumPy scalars as plain numbers (``7``, not ``np.int64(7)``)."""
    item = getattr(value, "item", None)
    if item is not None and getattr(value, "ndim", None) == 0:
        value = item()
    return repr(value)


__all__ = ["GranwaveError", "GranwaveWarning", "InputError", "PlasticityWarning", "SimulationError",
           "UnderResolvedWarning", "as_flags", "show"]
