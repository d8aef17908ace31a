"""BallastDEM: discrete element simulation of railway ballast beds.

The public API (DESIGN.md section 3): `Scene`, `Material`, the wall motions `Fixed`,
`ConstantVelocity` and `Sinusoid`, `Simulation` with its operations (`RunWriter`, ...), and the
errors `InputError`, `StabilityError`, `TimeStepError`.
"""
from ._version import __version__  # noqa: F401

from .errors import BallastError, InputError, StabilityError, TimeStepError  # noqa: F401
from .materials import Material  # noqa: F401
from .scene import Scene, Fixed, ConstantVelocity, Sinusoid, Plane, Mesh  # noqa: F401
from .clumps import ClumpTemplate  # noqa: F401
from . import clumps, shapes  # noqa: F401

try:
    from .simulation import Simulation  # noqa: F401
    from .operations import Operation, Trigger, Periodic, Callback  # noqa: F401
    from .writer import RunWriter  # noqa: F401
except ImportError as _exc:  # the compiled core is missing: explain how to build it
    if "_core" not in str(_exc):
        raise
    _core_error = _exc

    def __getattr__(name):
        if name in ("Simulation", "RunWriter", "Operation", "Trigger", "Periodic", "Callback"):
            raise ImportError(f"ballast.{name} needs the compiled core ballast._core, which did "
                              f"not import ({_core_error}); build it with `pip install -e .`")
        raise AttributeError(name)
