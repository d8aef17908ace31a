"""The display options of the BallastDEM 1.0 viewer, as one validated settings object.

Every option of the original OpenGL viewer (docs/display.md; the BallastDEM 1.0 manual, part 3) is a field of
`DisplayOptions`; `OPTIONS` maps the 15 numbered options to the manual section and to the
fields that implement them. Colours are anything matplotlib understands (``"white"``,
``"#ffcc00"``, ``(1, 0.8, 0)``).

>>> from analysis.render import DisplayOptions
>>> opts = DisplayOptions(background="yellow", color_by="diameter", size=(640, 360))
>>> opts.size
(640, 360)
>>> DisplayOptions(color_by="colour")
Traceback (most recent call last):
...
ValueError: display option 'color_by': expected one of speed, diameter, displacement, constant, blocks, got 'colour'
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

COLOR_BY = ("speed", "diameter", "displacement", "constant", "blocks")
LIGHTS = ("kit", "camera", "x", "y", "z", "-x", "-y", "-z")
CAMERAS = ("iso", "front", "back", "left", "right", "top", "bottom")
CHAINS = ("off", "with_particles", "alone")
AXES = ("x", "y", "z")
SPHERE_STYLES = ("impostor", "mesh")
WALL_STYLES = ("cutaway", "edges", "surface")


@dataclass(frozen=True)
class Option:
    number: int
    manual: str
    name: str
    fields: tuple
    meaning: str


#: the 15 options of the old viewer: number, manual section, name, the fields here, meaning
OPTIONS = (
    Option(1, "3.2.1", "Background", ("background",), "any background colour"),
    Option(2, "3.2.2", "Speed / Diameter", ("color_by", "cmap", "color_range",
                                            "color_percentiles", "colorbar",
                                            "displacement_from"),
           "colour by speed [m/s] or diameter [m] (or, new, displacement since a chosen "
           "frame), on a perceptual colour map, range from robust percentiles of the data, "
           "with a colour bar"),
    Option(3, "3.2.3", "Constant", ("color_by", "color"), "one colour for all particles"),
    Option(4, "3.2.4", "Light position", ("light",), "light placed on the X, Y or Z axis"),
    Option(5, "3.2.5", "Distinct blocks", ("color_by",),
           "each fragment (bonded cluster, or clump) in its own colour"),
    Option(6, "3.2.6", "Force chains", ("chains", "chain_threshold", "chain_width",
                                        "chain_cmap", "particle_opacity"),
           "chains as tubes coloured by force, width scaled by force; alone or with "
           "translucent particles"),
    Option(7, "3.2.7", "Section", ("section_axis", "section_front", "section_rear"),
           "front and rear cut planes: particles vanish from the front or from the back"),
    Option(8, "3.2.8", "Boundary", ("walls", "wall_style", "wall_color", "wall_opacity"),
           "walls shown or hidden, cut away in front of the bed, their colour and "
           "transparency"),
    Option(9, "3.2.9", "Time step", ("fps", "stride"), "playback speed of the animation"),
    Option(10, "3.1", "Picture size", ("size",), "image width and height [pixel]"),
    Option(11, "1.5", "Rotate, zoom, pan, perspective",
           ("camera", "camera_position", "focal_point", "view_up", "zoom", "parallel"),
           "camera preset or position, focal point, zoom, parallel or perspective"),
    Option(12, "1.5", "Print / save", ("frame",), "a still image of any frame"),
    Option(13, "1.5", "Non-stop", ("follow",),
           "draw a run while the simulation is still writing it"),
    Option(14, "3.1", "2D and 3D data", ("dimension",),
           "flat (2D) and 3D data; `data_format()` describes what is read"),
    Option(15, "1.5", "Statistics", ("stats",), "summary statistics of the frame as a table"),
)


def _fail(name, expected, got):
    raise ValueError(f"display option '{name}': expected {expected}, got {got!r}")


def _check_color(name, value):
    from matplotlib.colors import is_color_like
    if not is_color_like(value):
        _fail(name, "a colour name, '#rrggbb' or an (r, g, b) tuple in [0, 1]", value)


def _fraction(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        _fail(name, "a fraction in [0, 1]", value)
    if not 0.0 <= v <= 1.0:
        _fail(name, "a fraction in [0, 1]", value)
    return v


@dataclass(frozen=True)
class DisplayOptions:
    """How a frame of a run is drawn. Defaults give a clear picture of a ballast box.

    The number in brackets after each parameter is the section of the BallastDEM 1.0
    viewer's manual it comes from (docs/display.md's table lists them by option).

    Parameters
    ----------
    background : colour, default ``"white"``  [3.2.1]
    color_by : ``"speed"`` (default), ``"diameter"``, ``"displacement"``, ``"constant"`` or
        ``"blocks"``  [3.2.2, 3.2.3, 3.2.5]. ``"displacement"``: the length of each sphere's
        displacement [m] since frame ``displacement_from`` (`analysis.displacement`); its
        colour bar is in mm below 1 m. ``"blocks"`` gives each fragment its own colour: spheres joined by
        intact bonds (or bonded contacts) or belonging to one clump form one fragment; a
        fragment keeps the colour of its lowest sphere index, so an unbroken agglomerate keeps
        its colour and the pieces that break off get new ones.
    displacement_from : the reference frame of ``color_by="displacement"`` and of the
        displacement row of ``stats`` (negative counts from the end), default 0  [3.2.2]
    cmap : colour map of the spheres from low to high, default ``"viridis"`` (perceptually
        uniform and readable in grey and by colour-blind readers; ``"jet"`` was the old
        viewer's)  [3.2.2]
    color_range : None, ``"run"``, ``"frame"`` or ``(low, high)`` in the quantity's units.
        None: ``"run"`` for animations (over all frames drawn, so colours mean the same in
        every frame) and ``"frame"`` for stills and for ``follow``  [3.2.2]
    color_percentiles : ``(low, high)`` percentiles of the values (over the frame or the
        run) that span the colour map, default ``(2, 98)``: one fast sphere does not turn all
        others into the bottom colour; values outside take the end colours. ``(0, 100)`` is
        the data's min and max. The colour bar's title states the range used  [3.2.2]
    colorbar : draw the colour bars with units, default True  [3.2.2]
    color : the colour of ``color_by="constant"``, default ``"gold"``  [3.2.3]
    light : ``"kit"`` (default: pyvista's light kit), ``"camera"`` (head light), or a light on
        the ``"x"``, ``"y"``, ``"z"`` axis (``"-x"`` ... from the negative side)  [3.2.4]
    chains : ``"off"`` (default), ``"with_particles"`` or ``"alone"``  [3.2.6]
    chain_threshold : contacts whose normal force exceeds this are chains [N]; None: the
        frame's mean normal force over sphere-sphere contacts  [3.2.6]
    chain_width : line width of the strongest chain as a fraction of the mean sphere
        diameter; the width is proportional to the force (in 4 classes), default 0.4  [3.2.6]
    chain_cmap : colour map of the chains (their own colour bar, in N), default
        ``"cividis"``, distinct from the spheres' ``cmap``  [3.2.6]
    particle_opacity : 1 opaque (default); below 1 the spheres are translucent  [3.2.6]
    section_axis : ``"x"``, ``"y"`` (default) or ``"z"``: the depth axis of the section  [3.2.7]
    section_front, section_rear : fractions in [0, 1] of the spheres' extent along
        ``section_axis`` (0 at the low-coordinate side, the front), defaults 0 and 1. Spheres
        whose centre is below ``section_front`` or above ``section_rear`` are not drawn  [3.2.7]
    walls : draw the walls, default True  [3.2.8]
    wall_style : ``"cutaway"`` (default: a plane wall between the camera and the bed, and
        such triangles of an open mesh (a container), are drawn as outlines only; the others
        and closed meshes (solid bodies, e.g. the sleeper) as surfaces),
        ``"edges"`` (every wall as its outline) or ``"surface"`` (every wall as a
        surface)  [3.2.8]
    wall_color : default ``"lightgrey"``; wall_opacity : of the wall surfaces, in [0, 1],
        default 1 (the surfaces left by ``"cutaway"`` are behind or under the bed)  [3.2.8]
    fps : frames per second of the animation (its playback speed), default 10  [3.2.9]
    stride : draw every ``stride``-th frame, default 1  [3.2.9]
    size : ``(width, height)`` of the picture [pixel], default (1280, 720)  [3.1]
    camera : preset ``"iso"`` (default), ``"front"`` (from -y), ``"back"``, ``"left"`` (from
        -x), ``"right"``, ``"top"`` (from +z), ``"bottom"``  [1.5]
    camera_position, focal_point, view_up : explicit camera [m] (override the preset)  [1.5]
    zoom : > 0, default 1; parallel : parallel projection, default False  [1.5]
    frame : the frame of a still (negative counts from the end), default -1  [1.5]
    follow : keep drawing new frames until the writer closes the file  [1.5]
    dimension : ``"auto"`` (default), 2 or 3. 2D data (all sphere centres in one plane
        normal to an axis) is viewed along that axis with parallel projection  [3.1]
    stats : overlay a table of summary statistics of the frame, default False  [1.5]
    labels : time and load cycle label on every frame, default True. The cycle and its phase
        (0 to 1) count from the start of the load cycles of the run's cyclic test (root
        attribute ``cyclic_test``: ``t0``, ``frequency``, ``cycles``), "seating" before it;
        without a cyclic test from t = 0 at the frequency of a wall's sinusoidal motion
    cycle_frequency : load frequency [Hz] for the cycle label; None: from the cyclic test or
        the scene, or no cycle label
    sphere_style : ``"impostor"`` (default: shaded point sprites, fast, opaque or translucent)
        or ``"mesh"`` (one shared sphere mesh drawn at every centre by a glyph mapper: real
        geometry, where impostors' flat depth matters, e.g. spheres cut by walls; slower)
    sphere_resolution : segments around a sphere for ``sphere_style="mesh"``, default 8
    """

    background: object = "white"
    color_by: str = "speed"
    displacement_from: int = 0
    cmap: str = "viridis"
    color_range: object = None
    color_percentiles: tuple = (2.0, 98.0)
    colorbar: bool = True
    color: object = "gold"
    light: str = "kit"
    chains: str = "off"
    chain_threshold: float | None = None
    chain_width: float = 0.4
    chain_cmap: str = "cividis"
    particle_opacity: float = 1.0
    section_axis: str = "y"
    section_front: float = 0.0
    section_rear: float = 1.0
    walls: bool = True
    wall_style: str = "cutaway"
    wall_color: object = "lightgrey"
    wall_opacity: float = 1.0
    fps: float = 10.0
    stride: int = 1
    size: tuple = (1280, 720)
    camera: str = "iso"
    camera_position: tuple | None = None
    focal_point: tuple | None = None
    view_up: tuple | None = None
    zoom: float = 1.0
    parallel: bool = False
    frame: int = -1
    follow: bool = False
    dimension: object = "auto"
    stats: bool = False
    labels: bool = True
    cycle_frequency: float | None = None
    sphere_style: str = "impostor"
    sphere_resolution: int = 8
    extra: dict = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self):
        for name in ("background", "color", "wall_color"):
            _check_color(name, getattr(self, name))
        for name, allowed in (("color_by", COLOR_BY), ("light", LIGHTS), ("camera", CAMERAS),
                              ("chains", CHAINS), ("section_axis", AXES),
                              ("sphere_style", SPHERE_STYLES), ("wall_style", WALL_STYLES)):
            if getattr(self, name) not in allowed:
                _fail(name, "one of " + ", ".join(allowed), getattr(self, name))
        if isinstance(self.displacement_from, bool) or \
                not isinstance(self.displacement_from, (int, np.integer)):
            _fail("displacement_from", "a frame index (an integer, negative from the end)",
                  self.displacement_from)
        object.__setattr__(self, "displacement_from", int(self.displacement_from))
        import matplotlib
        for name in ("cmap", "chain_cmap"):
            if getattr(self, name) not in matplotlib.colormaps:
                _fail(name, "a matplotlib colour map name", getattr(self, name))
        try:
            plo, phi = (float(v) for v in self.color_percentiles)
        except (TypeError, ValueError):
            _fail("color_percentiles", "(low, high) percentiles", self.color_percentiles)
        if not 0.0 <= plo < phi <= 100.0:
            _fail("color_percentiles", "0 <= low < high <= 100", self.color_percentiles)
        object.__setattr__(self, "color_percentiles", (plo, phi))
        cr = self.color_range
        if cr is not None and cr not in ("run", "frame"):
            try:
                lo, hi = (float(v) for v in cr)
            except (TypeError, ValueError):
                _fail("color_range", "None, 'run', 'frame' or (low, high)", cr)
            if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
                _fail("color_range", "finite low < high", cr)
            object.__setattr__(self, "color_range", (lo, hi))
        for name in ("particle_opacity", "wall_opacity", "section_front", "section_rear"):
            object.__setattr__(self, name, _fraction(name, getattr(self, name)))
        if self.section_front >= self.section_rear:
            _fail("section_front", f"less than section_rear = {self.section_rear}",
                  self.section_front)
        if self.chain_threshold is not None:
            t = float(self.chain_threshold)
            if not (np.isfinite(t) and t >= 0):
                _fail("chain_threshold", "a force >= 0 [N] or None", self.chain_threshold)
            object.__setattr__(self, "chain_threshold", t)
        for name in ("chain_width", "fps", "zoom"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                _fail(name, "a positive number", v)
        if not (isinstance(self.stride, (int, np.integer)) and self.stride >= 1):
            _fail("stride", "an integer >= 1", self.stride)
        try:
            w, h = (int(v) for v in self.size)
        except (TypeError, ValueError):
            _fail("size", "(width, height) in pixels", self.size)
        if not (16 <= w <= 8192 and 16 <= h <= 8192):
            _fail("size", "width and height between 16 and 8192 pixels", self.size)
        object.__setattr__(self, "size", (w, h))
        for name in ("camera_position", "focal_point", "view_up"):
            v = getattr(self, name)
            if v is not None:
                a = np.asarray(v, dtype=float).reshape(-1)
                if a.shape != (3,) or not np.all(np.isfinite(a)):
                    _fail(name, "3 finite numbers [m]", v)
                object.__setattr__(self, name, tuple(float(x) for x in a))
        if self.dimension not in ("auto", 2, 3):
            _fail("dimension", "'auto', 2 or 3", self.dimension)
        if self.cycle_frequency is not None and not float(self.cycle_frequency) > 0:
            _fail("cycle_frequency", "a positive frequency [Hz] or None", self.cycle_frequency)
        if not (isinstance(self.sphere_resolution, int) and self.sphere_resolution >= 4):
            _fail("sphere_resolution", "an integer >= 4", self.sphere_resolution)

    def with_(self, **changes):
        """A copy with some options changed (validated again)."""
        return replace(self, **changes)

    @classmethod
    def names(cls):
        return [f.name for f in fields(cls) if f.name != "extra"]


def make_options(options=None, **kwargs):
    """`DisplayOptions` from an existing one and/or keyword arguments (unknown names fail)."""
    base = options if options is not None else DisplayOptions()
    if not isinstance(base, DisplayOptions):
        raise TypeError(f"options must be DisplayOptions, got {type(base).__name__}")
    unknown = sorted(set(kwargs) - set(DisplayOptions.names()))
    if unknown:
        raise ValueError(f"unknown display option '{unknown[0]}' (known: "
                         f"{', '.join(DisplayOptions.names())})")
    return replace(base, **kwargs) if kwargs else base
