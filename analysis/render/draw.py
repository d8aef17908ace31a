"""`FrameRenderer`: one off-screen pyvista scene, redrawn for each frame of a run.

The scene is built once (camera, lights, walls, text, colour bars) and each frame only swaps
the data sets, so a movie costs one render per frame. Spheres are never one mesh each:

* opaque spheres are point-sprite impostors (``vtkPointGaussianMapper``) with a sphere shader
  written here: per-pixel Lambert shading from the chosen light, radius in world units;
* the same impostors when translucent (``particle_opacity < 1``): pyvista's default splat
  shader renders them black (with or without depth peeling; docs/display.md), ours blends
  them;
* ``sphere_style="mesh"``: a ``vtkGlyph3DMapper`` of one shared sphere source (real geometry).

Colours are computed here in numpy (RGB per sphere) and passed as direct colours, so what a
sphere shows is exactly what `sphere_colors` says; the colour bars are pyvista scalar bars
(``scalar_bar_args``) of hidden stand-in meshes carrying the same colour map and range.
The colour range is robust by default: the 2nd to 98th percentile of the values
(`robust_range`), stated on the bar's title (`range_note`).
"""
from __future__ import annotations

import colorsys

import numpy as np

from .. import forcechains as _forcechains, fragments as _fragments
from ..displacement import displacement_magnitude, magnitude_unit
from ..walls import plane_box_polygon, scene_box, wall_surface  # noqa: F401
from . import headless
from .options import DisplayOptions

_AXIS = {"x": 0, "y": 1, "z": 2}
#: direction from the focal point to the camera, and the view-up vector, of each preset
PRESETS = {
    "iso": ((1.0, -1.6, 1.0), (0, 0, 1)),
    "front": ((0, -1, 0), (0, 0, 1)),
    "back": ((0, 1, 0), (0, 0, 1)),
    "left": ((-1, 0, 0), (0, 0, 1)),
    "right": ((1, 0, 0), (0, 0, 1)),
    "top": ((0, 0, 1), (0, 1, 0)),
    "bottom": ((0, 0, -1), (0, 1, 0)),
}
_FLAT_VIEW = {0: "right", 1: "front", 2: "top"}
#: light kit stand-in for the impostor shader: up, left, in front (view coordinates)
_KIT_VIEW = np.array([-0.35, 0.45, 0.82])
AMBIENT = 0.22


def _rgb(color):
    from matplotlib.colors import to_rgb
    return np.asarray(to_rgb(color))


def _u8(rgb):
    return np.clip(np.round(np.asarray(rgb, float) * 255.0), 0, 255).astype(np.uint8)


def use_font(prop, family="sans"):
    """Set a vtkTextProperty to DejaVu Sans (or Sans Mono), matplotlib's own font files: VTK's
    embedded Arial draws square brackets as parentheses, and units are in brackets."""
    import os
    import matplotlib
    import vtk
    name = "DejaVuSansMono.ttf" if family == "mono" else "DejaVuSans.ttf"
    path = os.path.join(matplotlib.get_data_path(), "fonts", "ttf", name)
    if os.path.exists(path):
        prop.SetFontFamily(vtk.VTK_FONT_FILE)
        prop.SetFontFile(path)


def text_color(background):
    """Black on a light background, white on a dark one."""
    r, g, b = _rgb(background)
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"


def map_colors(values, cmap, lo, hi):
    """(N, 3) uint8 colours of ``values`` on ``cmap`` between ``lo`` (first colour) and ``hi``."""
    import matplotlib
    cm = matplotlib.colormaps[cmap]
    t = np.clip((np.asarray(values, float) - lo) / (hi - lo if hi > lo else 1.0), 0.0, 1.0)
    return _u8(cm(t)[:, :3])


def robust_range(values, percentiles=(2.0, 98.0)):
    """(low, high) of ``values`` at the two ``percentiles`` (numpy's linear interpolation);
    (0, 1) when there is no finite value."""
    v = np.asarray(values, float).reshape(-1)
    v = v[np.isfinite(v)]
    if not len(v):
        return 0.0, 1.0
    lo, hi = np.percentile(v, percentiles)
    return float(lo), float(hi)


def _ordinal(p):
    p = float(p)
    if p == 0.0:
        return "min"
    if p == 100.0:
        return "max"
    n = f"{p:g}"
    if not p.is_integer():
        return n + "th"
    k = int(p)
    suffix = "th" if 10 <= k % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(k % 10, "th")
    return f"{k}{suffix}"


def range_note(percentiles, scope):
    """How the colour range was chosen, for the bar's title: ``"2nd-98th percentile of the
    run"`` (``scope``: ``"run"`` or ``"frame"``), ``"min-max of the frame"``."""
    lo, hi = (_ordinal(p) for p in percentiles)
    what = "min-max" if (lo, hi) == ("min", "max") else f"{lo}-{hi} percentile"
    return f"colours: {what} of the {scope}"


def block_colors(labels):
    """A colour per fragment label: hues spread by the golden ratio, so labels that differ
    get clearly different colours and a label keeps its colour in every frame."""
    lab = np.asarray(labels, np.int64)
    uniq, inv = np.unique(lab, return_inverse=True)
    h = np.mod(uniq * 0.6180339887498949 + 0.13, 1.0)
    s = 0.55 + 0.4 * np.mod(uniq * 0.381966, 1.0)
    v = 0.95 - 0.25 * np.mod(uniq * 0.2360679, 1.0)
    pal = np.array([colorsys.hsv_to_rgb(*x) for x in zip(h, s, v)]).reshape(-1, 3)
    return _u8(pal)[inv]


def flat_axis(positions, radius):
    """Axis (0, 1, 2) along which every centre has the same coordinate (2D data), or None."""
    p = np.asarray(positions, float)
    if len(p) < 2:
        return None
    ext = np.ptp(p, axis=0)
    scale = max(float(ext.max()), float(np.max(radius)) if len(radius) else 0.0, 1e-300)
    flat = np.flatnonzero(ext <= 1e-9 * scale)
    return int(flat[0]) if flat.size == 1 else None


def bar_title(options, high=None, reference=None, note=None):
    """Colour-bar title of the coloured quantity and the factor from SI to its unit.

    Speed [m/s] and diameter [m] are shown in SI; displacement in mm below 1 m (``high``: the
    top of the colour range [m], `analysis.displacement.magnitude_unit`), titled with its
    reference frame ``reference``; then ``note`` (how the range was chosen, `range_note`)."""
    if options.color_by == "speed":
        title, factor = "particle speed [m/s]", 1.0
    elif options.color_by == "diameter":
        title, factor = "particle diameter [m]", 1.0
    elif options.color_by == "displacement":
        unit, factor = magnitude_unit(0.0 if high is None else high)
        ref = options.displacement_from if reference is None else reference
        title = f"particle displacement since frame {ref} [{unit}]"
    else:
        return None, 1.0
    return (f"{title};  {note}" if note else title), factor


def displacement_reference(run, frame):
    """(index, positions [m]) of the reference frame of the displacement (negative from the
    end; out of range: IndexError)."""
    try:
        f = run.frame(frame)
    except IndexError as exc:
        raise IndexError(f"display option 'displacement_from': {exc}") from None
    return f.index, f.position


class FrameRenderer:
    """Draws frames of one run with one set of `DisplayOptions`.

    ``color_range``: (low, high) used for every frame (from `color_range_over`), or None to
    take each frame's own percentiles (``color_percentiles``). ``chain_range`` likewise for
    the chain forces [N]. ``note``: how ``color_range`` was chosen, for the bar's title
    (`range_note`); None for a range given as numbers.
    """

    def __init__(self, run, options: DisplayOptions, color_range=None, chain_range=None,
                 n_frames=None, note=None):
        self.pv = pv = headless.pyvista()
        self.run, self.o = run, options
        self.fixed_range, self.fixed_chain_range = color_range, chain_range
        self.n_frames = n_frames
        o = options
        self.range_note = range_note(o.color_percentiles, "frame") if color_range is None \
            else note
        self.cycle_test = run.cyclic_test() if hasattr(run, "cyclic_test") else None
        f0 = run.frame(0)
        self.mean_radius = float(run.radius.mean()) if run.n_spheres else 1.0
        self.axis2d = flat_axis(f0.position, run.radius) if o.dimension == "auto" else None
        if o.dimension == 2:
            self.axis2d = flat_axis(f0.position, run.radius)
            if self.axis2d is None:
                raise ValueError(f"display option 'dimension': 2 was asked for, but the "
                                 f"sphere centres of '{run.path}' do not lie in one plane "
                                 f"normal to x, y or z")
        self.lo, self.hi = self._domain(f0)
        self.bed_centre = f0.position.mean(axis=0) if run.n_spheres else \
            0.5 * (self.lo + self.hi)
        ax = _AXIS[o.section_axis]
        c = f0.position[:, ax] if run.n_spheres else np.zeros(1)
        a0, a1 = float(c.min()), float(c.max())
        self.section = (a0 + o.section_front * (a1 - a0), a0 + o.section_rear * (a1 - a0))
        self.section_all = o.section_front == 0.0 and o.section_rear == 1.0
        self.freq = o.cycle_frequency or run.load_frequency()
        # the displacement reference (colour and --stats): frame 0 is f0, read already
        self.reference_index = self.reference = None
        if o.color_by == "displacement" or o.stats:
            self.reference_index, self.reference = (
                (f0.index, f0.position) if o.displacement_from in (0, -run.n_frames())
                else displacement_reference(run, o.displacement_from))

        import vtk
        # plain FreeType text: the detecting backend hands some strings to matplotlib's
        # mathtext, which costs about a second per frame for the statistics table
        vtk.vtkTextRenderer.GetInstance().SetDefaultBackend(vtk.vtkTextRenderer.FreeType)
        self.pl = pl = pv.Plotter(off_screen=True, window_size=list(o.size), lighting="none")
        pl.set_background(o.background)
        self._camera()
        self._lights()
        self.tcolor = text_color(o.background)
        self._walls()
        self.spheres_actor = None
        self.chain_actors = []
        self._bars()
        self.label = self._text("top", 1.0) if o.labels else None
        self.stats_text = self._text("bottom", 0.8, font="courier") if o.stats else None
        self.last_stats = None

    #: margin of the text and the colour bars from the picture's edges [fraction of height]
    MARGIN = 0.025

    def font_size(self, scale=1.0):
        """Text height [pixel] for a picture of this height: 2.2 % of it, at least 8."""
        return max(8, int(round(scale * 0.022 * self.o.size[1])))

    def _text(self, where, scale, font="arial"):
        """A left-aligned text actor a margin in from the top or bottom left corner."""
        import vtk
        w, h = self.o.size
        m = self.MARGIN * h
        a = vtk.vtkTextActor()
        a.SetInput(" ")
        tp = a.GetTextProperty()
        tp.SetFontSize(self.font_size(scale))
        tp.SetColor(*_rgb(self.tcolor))
        use_font(tp, "mono" if font == "courier" else "sans")
        tp.SetJustificationToLeft()
        if where == "top":
            tp.SetVerticalJustificationToTop()
            a.SetDisplayPosition(int(round(m)), int(round(h - m)))
        else:
            tp.SetVerticalJustificationToBottom()
            a.SetDisplayPosition(int(round(m)), int(round(m)))
        self.pl.add_actor(a, name=f"text_{where}")
        return a

    # ------------------------------------------------------------------------ scene set-up
    def _domain(self, f0):
        return scene_box(f0.position, self.run.radius, self.run.walls)

    def _camera(self):
        o, pl = self.o, self.pl
        preset = o.camera
        if self.axis2d is not None and preset == "iso":
            preset = _FLAT_VIEW[self.axis2d]
        d, up = (np.asarray(v, float) for v in PRESETS[preset])
        center = 0.5 * (self.lo + self.hi)
        diag = float(np.linalg.norm(self.hi - self.lo))
        cam = pl.camera
        cam.focal_point = tuple(o.focal_point or center)
        pos = o.camera_position or tuple(np.asarray(cam.focal_point) +
                                         d / np.linalg.norm(d) * 3.0 * diag)
        cam.position = tuple(pos)
        cam.up = tuple(o.view_up or up)
        if o.parallel or self.axis2d is not None:
            pl.enable_parallel_projection()
        b = (self.lo[0], self.hi[0], self.lo[1], self.hi[1], self.lo[2], self.hi[2])
        if o.camera_position is None and o.focal_point is None:
            pl.renderer.ResetCamera(*b)
        else:
            pl.renderer.ResetCameraClippingRange(*b)
            cam.parallel_scale = 0.5 * diag
        cam.zoom(o.zoom)
        pl.renderer.ResetCameraClippingRange(*b)
        vt = pl.camera.GetViewTransformMatrix()
        self.view_rot = np.array([[vt.GetElement(r, c) for c in range(3)] for r in range(3)])
        self.center = center
        self.diag = diag

    def light_view_direction(self):
        """Unit direction towards the light in view coordinates (x right, y up, z to viewer)."""
        lt = self.o.light
        if lt == "kit":
            d = _KIT_VIEW
        elif lt == "camera":
            d = np.array([0.0, 0.0, 1.0])
        else:
            w = np.zeros(3)
            w[_AXIS[lt[-1]]] = -1.0 if lt.startswith("-") else 1.0
            d = self.view_rot @ w
        return d / np.linalg.norm(d)

    def _lights(self):
        pv, pl, lt = self.pv, self.pl, self.o.light
        if lt == "kit":
            pl.enable_lightkit()
        elif lt == "camera":
            pl.add_light(pv.Light(light_type="headlight"))
        else:
            w = np.zeros(3)
            w[_AXIS[lt[-1]]] = -1.0 if lt.startswith("-") else 1.0
            pl.add_light(pv.Light(position=tuple(self.center + w * 10 * self.diag),
                                  focal_point=tuple(self.center), light_type="scene light"))

    def _near(self, point, normal):
        """Whether the plane through ``point`` with ``normal`` has the camera and the
        spheres' centroid on opposite sides (it stands between them)."""
        cam = np.asarray(self.pl.camera.position, float)
        return ((cam - point) @ normal) * ((self.bed_centre - point) @ normal) < 0

    def near_wall(self, wall):
        """Whether a plane wall stands between the camera and the bed: `_walls` draws it
        cut away."""
        if wall.kind != "plane" or not self.run.n_spheres:
            return False
        return bool(self._near(wall.reference, wall.normal))

    def near_faces(self, wall):
        """Mask of the triangles of an open mesh wall (a container) that stand between the
        camera and the bed; none for a closed mesh (a solid body such as the sleeper, drawn
        whole) or without spheres."""
        tri = np.asarray(wall.triangles, np.int64)
        edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), 1)
        _, count = np.unique(edges, axis=0, return_counts=True)
        if not self.run.n_spheres or np.all(count == 2):
            return np.zeros(len(tri), bool)
        v = wall.vertices[tri]
        n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
        return np.array([bool(self._near(p, m)) for p, m in zip(v[:, 0], n)])

    def _walls(self):
        """Walls as surfaces or as outlines (``wall_style``; see `DisplayOptions`)."""
        self.wall_items = []
        if not self.o.walls:
            return
        pv, o = self.pv, self.o
        edge = tuple(0.45 * _rgb(o.wall_color))          # outlines darker than the surfaces

        def add(k, w, mesh, **kw):
            actor = self.pl.add_mesh(mesh, name=f"wall{k}_{len(self.wall_items)}", **kw)
            self.wall_items.append((k, w, mesh, mesh.points.copy(), actor))

        def faces_of(f):
            return np.concatenate([np.r_[len(x), x] for x in f])
        for k, w in enumerate(self.run.walls):
            pts, faces = wall_surface(w, w.reference, self.lo, self.hi)
            if not faces:
                continue
            if w.kind == "plane":
                if o.wall_style == "edges" or (o.wall_style == "cutaway" and
                                               self.near_wall(w)):
                    add(k, w, pv.PolyData(pts.copy(), lines=np.r_[len(pts) + 1,
                                                                  np.arange(len(pts)), 0]),
                        color=edge, line_width=2, lighting=False)
                else:       # a flat backdrop with its outline
                    add(k, w, pv.PolyData(pts.copy(), faces=faces_of(faces)),
                        color=o.wall_color, opacity=o.wall_opacity, lighting=False,
                        show_edges=True, edge_color=edge, line_width=1)
                continue
            near = np.ones(len(faces), bool) if o.wall_style == "edges" else \
                np.zeros(len(faces), bool) if o.wall_style == "surface" else \
                self.near_faces(w)
            if near.any():
                add(k, w, pv.PolyData(pts.copy(), faces=faces_of(
                    [f for f, c in zip(faces, near) if c])), color=edge, style="wireframe",
                    line_width=1, lighting=False)
            if not near.all():      # shaded: a solid body (the sleeper), a container's back
                add(k, w, pv.PolyData(pts.copy(), faces=faces_of(
                    [f for f, c in zip(faces, near) if not c])), color=o.wall_color,
                    opacity=o.wall_opacity, ambient=0.35, diffuse=0.65)

    def _bars(self):
        o, pv = self.o, self.pv
        self.sphere_bar = self.chain_bar = None
        self.bar_dummy = self.chain_dummy = None
        if not o.colorbar:
            return
        w, h = o.size
        m = self.MARGIN
        # below 800 pixels only the ends are labelled: a middle label meets the title
        common = dict(font_family="arial", color=self.tcolor, n_labels=5 if w >= 800 else 2,
                      fmt="%.3g", title_font_size=self.font_size(0.9),
                      label_font_size=self.font_size(0.8), bold=False, shadow=False,
                      unconstrained_font_size=True)
        if o.color_by in ("speed", "diameter", "displacement") and o.chains != "alone":
            title, _ = bar_title(o, None if self.fixed_range is None else self.fixed_range[1],
                                 self.reference_index, self.range_note)
            d = pv.PolyData(np.zeros((1, 3)))
            d["v"] = np.zeros(1)
            self.bar_dummy = self.pl.add_mesh(d, scalars="v", cmap=o.cmap, clim=(0, 1),
                                              show_scalar_bar=False, name="bar_dummy")
            self.bar_dummy.SetVisibility(False)
            # the bar sits below the picture's middle: shift the view up by 6 % of the height
            self.pl.camera.SetWindowCenter(0.0, -0.12)
            # wide enough for the title in a small picture (the font has a least size)
            bw = 0.6 if w >= 800 else 0.9
            # horizontal, bottom centre (right of the statistics table when there is one),
            # the title and labels inside the picture: the bar's box is its height
            self.sphere_bar = self.pl.add_scalar_bar(
                title, mapper=self.bar_dummy.mapper, position_x=0.5 if o.stats else
                (1.0 - bw) / 2, position_y=m, width=0.45 if o.stats else bw,
                height=max(0.17, 4.5 * self.font_size() / h), **common)
            self._style_bar(self.sphere_bar)
        if o.chains != "off":
            d = pv.PolyData(np.zeros((1, 3)))
            d["f"] = np.zeros(1)
            self.chain_dummy = self.pl.add_mesh(d, scalars="f", cmap=o.chain_cmap, clim=(0, 1),
                                                show_scalar_bar=False, name="chain_dummy")
            self.chain_dummy.SetVisibility(False)
            self.chain_bar = self.pl.add_scalar_bar(
                "chain force [N]", mapper=self.chain_dummy.mapper,
                vertical=True, position_x=1.0 - m * h / w - 0.13, position_y=0.25,
                width=0.13, height=0.6, **common)
            self._style_bar(self.chain_bar)

    def _style_bar(self, bar):
        """Our font on a scalar bar, and a thinner colour strip: room for the title and
        labels inside the bar's box."""
        use_font(bar.GetTitleTextProperty())
        use_font(bar.GetLabelTextProperty())
        bar.SetBarRatio(0.15)
        bar.SetVerticalTitleSeparation(max(2, self.font_size(0.5)))

    # ------------------------------------------------------------------------------ colours
    def sphere_values(self, fr):
        """The coloured quantity of each sphere: speed [m/s], diameter [m] or the length of
        its displacement since the reference frame [m] (else None)."""
        if self.o.color_by == "speed":
            return np.linalg.norm(fr.velocity, axis=1)
        if self.o.color_by == "diameter":
            return 2.0 * self.run.radius
        if self.o.color_by == "displacement":
            return displacement_magnitude(fr.position, self.reference)
        return None

    def fragment_labels(self, fr):
        run = self.run
        if (run.bond_pairs is not None and len(run.bond_pairs)
                and len(fr.bond_intact) == len(run.bond_pairs)):
            pairs, intact = run.bond_pairs, fr.bond_intact
        else:           # intact bonds are the bonded sphere-sphere contacts of the frame
            c = fr.contacts
            sel = c["bonded"] & (c["j"] >= 0)
            pairs, intact = np.stack([c["i"][sel], c["j"][sel]], 1), None
        if intact is not None:
            pairs = pairs[np.asarray(intact, bool)]
        # the lowest sphere index of each fragment: an unbroken agglomerate keeps its colour
        return _fragments.fragment_roots(run.n_spheres, pairs, run.body_of)

    def sphere_colors(self, fr):
        """(N, 3) uint8 colour of every sphere of frame ``fr`` and the range used (or None)."""
        o, n = self.o, self.run.n_spheres
        if o.color_by == "constant":
            return np.tile(_u8(_rgb(o.color)), (n, 1)), None
        if o.color_by == "blocks":
            return block_colors(self.fragment_labels(fr)), None
        v = self.sphere_values(fr)
        if self.fixed_range is not None:
            lo, hi = self.fixed_range
        else:
            lo, hi = robust_range(v, o.color_percentiles)
        if not hi > lo:            # all equal (e.g. all at rest): they take the low end
            hi = lo + (abs(lo) if lo else 1.0)
        return map_colors(v, o.cmap, lo, hi), (lo, hi)

    def visible(self, fr):
        """Mask of the spheres inside the section [front, rear] along the section axis."""
        if self.section_all:
            return np.ones(self.run.n_spheres, bool)
        c = fr.position[:, _AXIS[self.o.section_axis]]
        return (c >= self.section[0]) & (c <= self.section[1])

    # ----------------------------------------------------------------------------- drawing
    def _splat_code(self):
        L = self.light_view_direction()
        return ("//VTK::Color::Impl\n"
                "float dist = dot(offsetVCVSOutput.xy, offsetVCVSOutput.xy);\n"
                "if (dist > 1.0) { discard; }\n"
                "vec3 nrm = vec3(offsetVCVSOutput.xy, sqrt(1.0 - dist));\n"
                f"float shade = {AMBIENT:.3f} + {1 - AMBIENT:.3f} * max(dot(nrm, "
                f"vec3({L[0]:.6f}, {L[1]:.6f}, {L[2]:.6f})), 0.0);\n"
                "ambientColor *= shade;\n"
                "diffuseColor *= shade;\n")

    def _sphere_data(self, fr, mask, rgb):
        pts = fr.position[mask]
        d = self.pv.PolyData(pts if len(pts) else np.zeros((1, 3)))
        if len(pts):
            d["radius"] = self.run.radius[mask]
            d["rgb"] = rgb[mask]
        else:           # nothing visible: one zero-size point keeps the mapper valid
            d["radius"] = np.zeros(1)
            d["rgb"] = np.zeros((1, 3), np.uint8)
        return d

    def _make_spheres_actor(self, data):
        o, pv = self.o, self.pv
        if o.sphere_style == "impostor":
            a = self.pl.add_mesh(data, style="points_gaussian", render_points_as_spheres=True,
                                 emissive=False, scalars="rgb", rgb=True,
                                 show_scalar_bar=False, name="spheres")
            m = a.mapper
            # our own splat shader shades per pixel; with it, translucent impostors blend
            # correctly (pyvista's default one renders them black)
            m.SetSplatShaderCode(self._splat_code())
            m.SetScaleArray("radius")
            m.SetScaleFactor(1.0)
            a.prop.opacity = o.particle_opacity
        else:
            import vtk
            src = vtk.vtkSphereSource()
            src.SetRadius(1.0)
            src.SetThetaResolution(o.sphere_resolution)
            src.SetPhiResolution(max(4, o.sphere_resolution * 2 // 3))
            m = vtk.vtkGlyph3DMapper()
            m.SetSourceConnection(src.GetOutputPort())
            m.SetInputData(data)
            m.SetScaleArray("radius")
            m.SetScaleModeToScaleByMagnitude()
            m.SetScaleFactor(1.0)
            m.OrientOff()
            a = pv.Actor(mapper=m)
            a.prop.opacity = o.particle_opacity
            a.prop.ambient = AMBIENT
            a.prop.diffuse = 1.0 - AMBIENT
            self.pl.add_actor(a, name="spheres")
        m.SetScalarModeToUsePointFieldData()
        m.SelectColorArray("rgb")
        m.SetColorModeToDirectScalars()
        m.ScalarVisibilityOn()
        return a

    def pixels_per_metre(self):
        """Picture pixels per metre at the focal point (for line widths)."""
        cam, h = self.pl.camera, self.o.size[1]
        if cam.parallel_projection:
            return h / (2.0 * cam.parallel_scale)
        d = np.linalg.norm(np.subtract(cam.position, cam.focal_point))
        return h / (2.0 * d * np.tan(np.radians(cam.view_angle) / 2.0))

    CHAIN_CLASSES = 4

    def _chain_data(self, fr, mask):
        """Chain lines grouped in width classes: [(width [pixel], PolyData), ...]."""
        # display option 3.2.6: the force network above a plain force threshold
        i, j, f, thr = _forcechains.strong_contacts(fr.contacts, self.o.chain_threshold)
        keep = mask[i] & mask[j] if len(i) else np.zeros(0, bool)
        i, j, f = i[keep], j[keep], f[keep]
        if self.fixed_chain_range is not None:
            lo, hi = self.fixed_chain_range
        else:       # from the threshold to the upper percentile of the chains' forces
            lo, hi = (thr, max(thr, robust_range(f, self.o.color_percentiles)[1])) \
                if len(f) else (0.0, 1.0)
        if not hi > lo:
            hi = lo + (abs(lo) * 1e-6 or 1e-12)
        self.chain_count, self.chain_threshold_used, self.chain_range = len(f), thr, (lo, hi)
        if not len(f):
            return []
        fmax = max(hi, float(f.max()))
        # the width goes with the force; drawn as line impostors (tubes on the GPU, nearly
        # free) in a few classes, since one line set has one width
        wmax = self.o.chain_width * 2.0 * self.mean_radius * self.pixels_per_metre()
        cls = np.minimum((f / fmax * self.CHAIN_CLASSES).astype(int), self.CHAIN_CLASSES - 1)
        rgb = map_colors(f, self.o.chain_cmap, lo, hi)
        out = []
        for c in range(self.CHAIN_CLASSES):
            sel = np.flatnonzero(cls == c)
            if not sel.size:
                continue
            m = sel.size
            pts = np.empty((2 * m, 3))
            pts[0::2], pts[1::2] = fr.position[i[sel]], fr.position[j[sel]]
            lines = np.c_[np.full(m, 2), np.arange(0, 2 * m, 2),
                          np.arange(1, 2 * m, 2)].ravel()
            d = self.pv.PolyData(pts, lines=lines)
            d["rgb"] = np.repeat(rgb[sel], 2, axis=0)
            out.append((max(1.0, wmax * (c + 1) / self.CHAIN_CLASSES), d))
        return out

    def draw(self, fr):
        """Draw frame ``fr`` (a `runread.Frame`) and return the picture, (H, W, 3) uint8."""
        o, pl = self.o, self.pl
        mask = self.visible(fr)
        crange = None
        if o.chains != "alone":
            rgb, crange = self.sphere_colors(fr)
            data = self._sphere_data(fr, mask, rgb)
            if self.spheres_actor is None:
                self.spheres_actor = self._make_spheres_actor(data)
            else:
                self.spheres_actor.mapper.SetInputData(data)
            self.spheres_actor.SetVisibility(bool(mask.any()))
            if self.bar_dummy is not None and crange is not None:
                title, factor = bar_title(o, crange[1], self.reference_index, self.range_note)
                self.bar_dummy.mapper.scalar_range = (crange[0] * factor, crange[1] * factor)
                if self.sphere_bar is not None and self.sphere_bar.GetTitle() != title:
                    self.sphere_bar.SetTitle(title)
        if o.chains != "off":
            for a in self.chain_actors:
                pl.remove_actor(a, render=False)
            self.chain_actors = [
                pl.add_mesh(d, scalars="rgb", rgb=True, line_width=w,
                            render_lines_as_tubes=True, ambient=0.3, show_scalar_bar=False,
                            name=f"chains{k}", render=False)
                for k, (w, d) in enumerate(self._chain_data(fr, mask))]
            if self.chain_dummy is not None:
                self.chain_dummy.mapper.scalar_range = self.chain_range
        for k, w, mesh, base, _ in self.wall_items:
            if k < len(fr.wall_position):
                mesh.points = base + (fr.wall_position[k] - w.reference)
        if self.label is not None:
            self.label.SetInput(self.label_text(fr))
        if self.stats_text is not None:
            from .stats import frame_statistics, format_statistics
            self.last_stats = frame_statistics(self, fr, mask)
            self.stats_text.SetInput(format_statistics(self.last_stats))
        pl.render()
        return pl.screenshot(return_img=True)

    def cycle_phase(self, t):
        """(cycle, phase) of the load at time ``t`` [s]: cycle 1, 2 ... and the phase in
        [0, 1) within it, counted from the cyclic test's ``t0`` (the end of seating; 0 without
        a cyclic test); cycle 0 before t0 (seating); None without a load frequency. After the
        test's last cycle: (cycles, 1.0)."""
        if not self.freq:
            return None
        info = self.cycle_test or {}
        t0 = float(info.get("t0") or 0.0)
        u = (t - t0) * self.freq
        if u < -1e-9:
            return 0, 0.0
        k = int(np.floor(u + 1e-9))
        n = info.get("cycles")
        if n and k >= int(n):
            return int(n), 1.0
        return k + 1, max(u - k, 0.0)

    def label_text(self, fr):
        """The frame's label: time, step and frame; then the load cycle and its phase."""
        n = f"/{self.n_frames - 1}" if self.n_frames else ""
        s = f"t = {fr.time:.4f} s   (step {fr.step}, frame {fr.index}{n})"
        cp = self.cycle_phase(fr.time)
        if cp is not None:
            info = self.cycle_test or {}
            if cp[0] == 0:
                t0 = info.get("t0")
                s += "\nseating" + (f": load cycles from t = {t0:.4f} s" if t0 else "")
            else:
                of = f" of {int(info['cycles'])}" if info.get("cycles") else ""
                s += f"\nload cycle {cp[0]}{of}, phase {cp[1]:.2f}  ({self.freq:g} Hz)"
        return s

    def close(self):
        self.pl.close()


#: most values pooled for a run's colour range: beyond, every k-th frame is taken
POOL_MAX = 4_000_000


def color_range_over(run, frames, options):
    """(low, high) of the coloured quantity over ``frames`` (``color_range="run"``): the
    ``color_percentiles`` of the values of every sphere in every frame pooled (evenly spaced
    frames when that is more than `POOL_MAX` values); the diameter's over the spheres."""
    if options.color_by == "diameter":
        return robust_range(2.0 * run.radius, options.color_percentiles)
    if options.color_by not in ("speed", "displacement") or options.chains == "alone":
        return None
    ref = None
    if options.color_by == "displacement":
        ref = displacement_reference(run, options.displacement_from)[1]
    frames = list(frames)
    every = max(1, -(-len(frames) * max(run.n_spheres, 1) // POOL_MAX))
    vals = [run.speeds(k) if ref is None else
            displacement_magnitude(run.frame(k).position, ref) for k in frames[::every]]
    vals = [v for v in vals if len(v)]
    return robust_range(np.concatenate(vals), options.color_percentiles) if vals else None
