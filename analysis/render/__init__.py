"""Off-screen pictures and animations of run files, with the display options of the
BallastDEM 1.0 viewer (docs/display.md; the BallastDEM 1.0 manual, part 3). Reads run files only.

>>> from analysis.render import snapshot, animate, DisplayOptions, OPTIONS
>>> snapshot("run.h5", "still.png", frame=-1, color_by="speed", camera="front")  # doctest: +SKIP
>>> animate("run.h5", "movie.mp4", fps=15, stride=2, chains="with_particles",
...         particle_opacity=0.3)                                                # doctest: +SKIP
>>> [o.name for o in OPTIONS][:3]
['Background', 'Speed / Diameter', 'Constant']

Rendering needs OpenGL without a display: EGL (Mesa llvmpipe on a CPU) or OSMesa. The first
picture of a process probes that in a subprocess (`headless.probe`), so a missing library is
a `RenderingUnavailable` error naming what to install, not a crash.
"""
from .headless import RenderingUnavailable, probe, require_rendering
from .movie import AnimationInfo, animate, snapshot
from .options import OPTIONS, DisplayOptions, make_options
from .runread import RunData, RunReadError, data_format

__all__ = ["AnimationInfo", "DisplayOptions", "OPTIONS", "RenderingUnavailable", "RunData",
           "RunReadError", "animate", "data_format", "make_options", "probe",
           "require_rendering", "snapshot"]
