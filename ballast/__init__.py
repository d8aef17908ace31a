"""BallastDEM: discrete element simulation of railway ballast beds.

The public API (the design document's section 3): `Scene`, `Material`, the wall motions `Fixed`,
`ConstantVelocity` and `Sinusoid`, `Simulation` with its operations (`RunWriter`, ...), and the
errors `InputError`, `StabilityError`, `TimeStepError`.

The names load on first use (PEP 562), so that ``import ballast.runfile`` (the run-file schema,
which the analysis package reads files with) does not load the solver or the compiled core.
"""
import importlib

from ._version import __version__  # noqa: F401

#: public name -> the submodule that defines it
_NAMES = {
    "BallastError": "errors", "InputError": "errors", "StabilityError": "errors",
    "TimeStepError": "errors",
    "Material": "materials",
    "Scene": "scene", "Fixed": "scene", "ConstantVelocity": "scene", "Sinusoid": "scene",
    "Plane": "scene", "Mesh": "scene",
    "ClumpTemplate": "clumps",
    "Simulation": "simulation",
    "Operation": "operations", "Trigger": "operations", "Periodic": "operations",
    "Callback": "operations",
    "RunWriter": "writer",
}
#: submodules reachable as attributes (``ballast.scene.Fixed``) without importing them first
_SUBMODULES = ("agglomerate", "bodies", "bonds", "check", "clumps", "crushing", "errors",
               "inputs", "materials", "operations", "runfile", "scene", "scenes", "shapes", "simulation", "stability_map", "sweep", "timestep", "writer")
#: what needs the compiled core ballast._core
_CORE = ("Simulation", "RunWriter", "Operation", "Trigger", "Periodic", "Callback")

__all__ = ["__version__", *_NAMES]


def __getattr__(name):
    if name in _NAMES:
        try:
            value = getattr(importlib.import_module("." + _NAMES[name], __name__), name)
        except ImportError as exc:   # the compiled core is missing: explain how to build it
            if name not in _CORE or "_core" not in str(exc):
                raise
            raise ImportError(f"ballast.{name} needs the compiled core ballast._core, which did "
                              f"not import ({exc}); build it with `pip install -e .`") from exc
    elif name in _SUBMODULES:
        value = importlib.import_module("." + name, __name__)
    else:
        raise AttributeError(f"module 'ballast' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_NAMES) | set(_SUBMODULES))
