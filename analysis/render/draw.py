"""`FrameRenderer`: one off-screen pyvista scene, redrawn for each frame of a run.

The scene is built once (camera, lights, walls, text, colour bars) and each frame only swaps
the data sets, so a movie costs one render per frame. Spheres are never one mesh each:

* opaque spheres are point-sprite impostors (``vtkPointGaussianMapper``) with a sphere shader
  written here: per-pixel Lambert shading from the chosen light, radius in world units;
* the same impostors when translucent (``particle_opacity < 1``): pyvista's default splat
  shader renders them black (../shared/reference/ecosystem.md item 3), ours blends them;
* ``sphere_style="mesh"``: a ``vtkGlyph3DMapper`` of one shared sphere source (real geometry).

Colours are computed here in numpy (RGB per sphere) and passed as direct colours, so what a
sphere shows is exactly what `sphere_colors` says; the colour bars are separate actors.
"""
from __future__ import annotations

import colorsys

import numpy as np

from .. import forcechains as _forcechains, fragments as _fragments
from ..displacement import displacement_magnitude, magnitude_unit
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


def plane_box_polygon(point, normal, lo, hi):
    """Vertices (K, 3) of the polygon where a plane cuts the box [lo, hi], in order."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    n = np.asarray(normal, float)
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])])
    d = (corners - point) @ n
    pts = []
    for a in range(8):
        for b in range(a + 1, 8):
            if np.count_nonzero(corners[a] != corners[b]) != 1:
                continue          # not an edge of the box
            if d[a] == 0:
                pts.append(corners[a])
            if d[a] * d[b] < 0:
                pts.append(corners[a] + d[a] / (d[a] - d[b]) * (corners[b] - corners[a]))
    if len(pts) < 3:
        return np.zeros((0, 3))
    pts = np.unique(np.round(np.array(pts), 12), axis=0)
    c = pts.mean(axis=0)
    u = np.cross(n, [1, 0, 0] if abs(n[0]) < 0.9 else [0, 1, 0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ang = np.arctan2((pts - c) @ v, (pts - c) @ u)
    return pts[np.argsort(ang)]


def bar_title(options, high=None, reference=None):
    """Colour-bar title of the coloured quantity and the factor from SI to its unit.

    Speed [m/s] and diameter [m] are shown in SI; displacement in mm below 1 m (``high``: the
    top of the colour range [m], `analysis.displacement.magnitude_unit`), titled with its
    reference frame ``reference``."""
    if options.color_by == "speed":
        return "speed [m/s]", 1.0
    if options.color_by == "diameter":
        return "diameter [m]", 1.0
    if options.color_by == "displacement":
        unit, factor = magnitude_unit(0.0 if high is None else high)
        ref = options.displacement_from if reference is None else reference
        return f"displacement since frame {ref} [{unit}]", factor
    return None, 1.0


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
    take each frame's own min and max. ``chain_range`` likewise for the chain forces [N].
    """

    def __init__(self, run, options: DisplayOptions, color_range=None, chain_range=None,
                 n_frames=None):
        self.pv = pv = headless.pyvista()
        self.run, self.o = run, options
        self.fixed_range, self.fixed_chain_range = color_range, chain_range
        self.n_frames = n_frames
        o = options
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
        self.label = pl.add_text(" ", position="upper_left", font_size=10, color=self.tcolor) \
            if o.labels else None
        self.stats_text = pl.add_text(" ", position="lower_left", font_size=8,
                                      color=self.tcolor, font="courier") if o.stats else None
        self.last_stats = None

    # ------------------------------------------------------------------------ scene set-up
    def _domain(self, f0):
        pts = [f0.position - self.run.radius[:, None], f0.position + self.run.radius[:, None]] \
            if self.run.n_spheres else []
        for w in self.run.walls:
            pts.append(w.vertices if w.kind == "mesh" else w.reference[None])
        allp = np.concatenate([np.asarray(p).reshape(-1, 3) for p in pts]) if pts else \
            np.zeros((1, 3))
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        pad = 0.03 * max(float(np.linalg.norm(hi - lo)), 1e-9)
        return lo - pad, hi + pad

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

    def _walls(self):
        self.wall_items = []
        if not self.o.walls:
            return
        pv = self.pv
        for k, w in enumerate(self.run.walls):
            if w.kind == "plane":
                poly_pts = plane_box_polygon(w.reference, w.normal, self.lo, self.hi)
                if len(poly_pts) < 3:
                    continue
                mesh = pv.PolyData(poly_pts, faces=np.r_[len(poly_pts), np.arange(len(poly_pts))])
            else:
                tri = w.triangles
                mesh = pv.PolyData(w.vertices.copy(),
                                   faces=np.c_[np.full(len(tri), 3), tri].ravel())
            actor = self.pl.add_mesh(mesh, color=self.o.wall_color, opacity=self.o.wall_opacity,
                                     ambient=0.35, diffuse=0.65, show_edges=False,
                                     name=f"wall{k}")
            self.wall_items.append((k, w, mesh, mesh.points.copy(), actor))

    def _bars(self):
        o, pv = self.o, self.pv
        self.sphere_bar = self.chain_bar = None
        self.bar_dummy = self.chain_dummy = None
        if not o.colorbar:
            return
        common = dict(font_family="times", color=self.tcolor, title_font_size=14,
                      label_font_size=12, n_labels=5 if o.size[0] >= 800 else 3, fmt="%.3g")
        if o.color_by in ("speed", "diameter", "displacement") and o.chains != "alone":
            title, _ = bar_title(o, None if self.fixed_range is None else self.fixed_range[1],
                                 self.reference_index)
            d = pv.PolyData(np.zeros((1, 3)))
            d["v"] = np.zeros(1)
            self.bar_dummy = self.pl.add_mesh(d, scalars="v", cmap=o.cmap, clim=(0, 1),
                                              show_scalar_bar=False, name="bar_dummy")
            self.bar_dummy.SetVisibility(False)
            # the bar sits below the picture's middle: shift the view up by 6 % of the height
            self.pl.camera.SetWindowCenter(0.0, -0.12)
            self.sphere_bar = self.pl.add_scalar_bar(
                title, mapper=self.bar_dummy.mapper, position_x=0.56 if o.stats else 0.3, position_y=0.02,
                width=0.4, height=0.06, **common)
        if o.chains != "off":
            d = pv.PolyData(np.zeros((1, 3)))
            d["f"] = np.zeros(1)
            self.chain_dummy = self.pl.add_mesh(d, scalars="f", cmap=o.cmap, clim=(0, 1),
                                                show_scalar_bar=False, name="chain_dummy")
            self.chain_dummy.SetVisibility(False)
            self.chain_bar = self.pl.add_scalar_bar(
                "force [N]", mapper=self.chain_dummy.mapper, vertical=True,
                position_x=0.86, position_y=0.2, width=0.06, height=0.6, **common)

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
            lo, hi = (float(v.min()), float(v.max())) if len(v) else (0.0, 1.0)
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
        else:
            lo, hi = (thr, float(f.max())) if len(f) else (0.0, 1.0)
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
        rgb = map_colors(f, self.o.cmap, lo, hi)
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
                title, factor = bar_title(o, crange[1], self.reference_index)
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
            self.label.SetText(2, self.label_text(fr))
        if self.stats_text is not None:
            from .stats import frame_statistics, format_statistics
            self.last_stats = frame_statistics(self, fr, mask)
            self.stats_text.SetText(0, format_statistics(self.last_stats))
        pl.render()
        return pl.screenshot(return_img=True)

    def label_text(self, fr):
        n = f"/{self.n_frames - 1}" if self.n_frames else ""
        s = f"t = {fr.time:.6g} s   step {fr.step}   frame {fr.index}{n}"
        if self.freq:
            s += f"\nload cycle {int(np.floor(fr.time * self.freq + 1e-9)) + 1}" \
                 f" ({fr.time * self.freq:.2f} cycles at {self.freq:g} Hz)"
        return s

    def close(self):
        self.pl.close()


def color_range_over(run, frames, options):
    """(low, high) of the coloured quantity over ``frames`` (for ``color_range="run"``)."""
    if options.color_by == "diameter":
        d = 2.0 * run.radius
        return float(d.min()), float(d.max())
    if options.color_by not in ("speed", "displacement") or options.chains == "alone":
        return None
    ref = None
    if options.color_by == "displacement":
        ref = displacement_reference(run, options.displacement_from)[1]
    lo, hi = np.inf, -np.inf
    for k in frames:
        s = run.speeds(k) if ref is None else \
            displacement_magnitude(run.frame(k).position, ref)
        if len(s):
            lo, hi = min(lo, float(s.min())), max(hi, float(s.max()))
    return (lo, hi) if np.isfinite(lo) else None
