"""Exceptions raised by BallastDEM.

`InputError` names the file, line and field of a malformed input; `StabilityError` names the
step, the particle and a safe time step when the step loop detects a blow-up.
"""


class BallastError(Exception):
    """Base class of every error raised by this package."""


class InputError(BallastError, ValueError):
    """A malformed scene, parameter, structure or mesh input.

    Parameters
    ----------
    message : str
        What was wrong and what was expected.
    file : str or None
        The file the value came from (None for values given in Python).
    line : int or None
        1-based line number in ``file``.
    field : str or None
        The key, column or argument name.
    """

    def __init__(self, message, file=None, line=None, field=None):
        self.file, self.line, self.field, self.reason = file, line, field, message
        where = []
        if file is not None:
            where.append(str(file))
        if line is not None:
            where.append(f"line {line}")
        if field is not None:
            where.append(f"field '{field}'")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class StabilityError(BallastError, RuntimeError):
    """The integration became unstable (NaN, energy blow-up, or excessive overlap).

    Attributes
    ----------
    step : int
        Step at which the problem was detected.
    particle : int
        Index of the sphere concerned (-1 when no single sphere is to blame).
    safe_dt : float
        A time step [s] that the stability rule considers safe for this scene.
    kind : str
        ``"nan"``, ``"energy"`` or ``"overlap"``.
    """

    def __init__(self, kind, step, particle, safe_dt, detail=""):
        self.kind, self.step, self.particle, self.safe_dt = kind, step, particle, safe_dt
        what = {"nan": "a non-finite position, velocity or force",
                "energy": "runaway kinetic energy",
                "overlap": "an overlap beyond the allowed fraction of a radius"}.get(kind, kind)
        msg = (f"unstable integration at step {step}: {what} at sphere {particle}"
               f"{'; ' + detail if detail else ''}. A safe time step for this scene is "
               f"dt = {safe_dt:.6g} s")
        super().__init__(msg)


class TimeStepError(BallastError, ValueError):
    """A requested time step above the stable limit (pass ``force_dt=True`` to override)."""
