"""Stills and animations of a run file: `snapshot`, `animate` (MP4 or GIF), following a run.

>>> from analysis.render import snapshot, animate
>>> img = snapshot("run.h5", "still.png", frame=-1, color_by="diameter")
>>> img.shape                                    # RGB, the default 1280 x 720
(720, 1280, 3)
>>> animate("run.h5", "movie.mp4", fps=15, stride=2, camera="front")         # doctest: +SKIP
>>> animate("run.h5", "live.mp4", follow=True)   # while `ballast run` writes it  # doctest: +SKIP
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from .options import make_options
from .runread import RunData, RunReadError, open_when_ready


@dataclass
class AnimationInfo:
    """What `animate` wrote: ``path``, ``frames`` (indices of the run's frames drawn),
    ``fps`` [1/s], ``size`` (width, height) [pixel], ``seconds``: the wall time it took [s];
    ``duration``: the clip's length [s of video], ``simulated``: the run time it shows
    [s]; ``color_range``: (low, high) of the spheres' colours in SI units (None: per frame,
    or no colour scale) and ``colorbar_title``: the title of their colour bar."""

    path: str
    frames: list
    fps: float
    size: tuple
    seconds: float
    simulated: float = 0.0
    color_range: tuple | None = None
    colorbar_title: str | None = None

    @property
    def n_frames(self):
        return len(self.frames)

    @property
    def duration(self):
        """Length of the clip [s of video]: frames / fps."""
        return self.n_frames / float(self.fps)

    def describe(self):
        """One line for the user: the clip's length, not the time it took to make."""
        w, h = self.size
        return (f"{self.n_frames} frames at {self.fps:g} fps = {self.duration:.1f} s of video, "
                f"{w}x{h}, showing {self.simulated:.4g} s of the run")


def _open(run):
    return (run, False) if isinstance(run, RunData) else (RunData(run), True)


def _resolve_frame(run, frame, time_=None):
    n = run.n_frames()
    if n == 0:
        raise RunReadError(f"'{run.path}' holds no complete frame yet")
    if time_ is not None:
        return int(np.argmin(np.abs(run.times() - float(time_))))
    return run._index(int(frame))


def snapshot(run, path=None, frame=None, time=None, options=None, **opts):
    """A still of one frame as an (H, W, 3) uint8 array, also written to ``path`` if given.

    ``run``: a run file path (or `RunData`); ``frame``: its index (negative from the end;
    default the ``frame`` option, -1); ``time`` [s]: the frame nearest to that time instead.
    Other keywords are `DisplayOptions` fields. The picture format follows the extension
    (``.png``, ``.jpg``, ...).
    """
    o = make_options(options, **opts)
    from .draw import FrameRenderer, color_range_over, range_note
    run, own = _open(run)
    try:
        k = _resolve_frame(run, o.frame if frame is None else frame, time)
        cr = o.color_range
        rng = cr if isinstance(cr, tuple) else \
            (color_range_over(run, range(run.n_frames()), o) if cr == "run" else None)
        if o.color_by == "diameter" and rng is None:
            rng = color_range_over(run, [], o)
        note = None if isinstance(cr, tuple) else range_note(
            o.color_percentiles, "spheres" if o.color_by == "diameter" else "run")
        r = FrameRenderer(run, o, color_range=rng, n_frames=run.n_frames(), note=note)
        try:
            img = r.draw(run.frame(k))
        finally:
            r.close()
    finally:
        if own:
            run.close()
    if path is not None:
        from ballast.runfile.extras import require
        iio = require("render", "imageio.v2")
        iio.imwrite(os.fspath(path), img)
    return img


class _MovieWriter:
    """MP4 (H.264 through imageio-ffmpeg) or GIF (pillow), chosen by the extension."""

    def __init__(self, path, fps, size):
        from ballast.runfile.extras import require
        iio = require("render", "imageio.v2")
        self.path = os.fspath(path)
        ext = os.path.splitext(self.path)[1].lower()
        w, h = size
        if ext in (".mp4", ".m4v", ".mov", ".mkv"):
            if w % 2 or h % 2:
                raise ValueError(f"display option 'size': H.264 video needs an even width and "
                                 f"height, got {w}x{h} (for '{self.path}')")
            require("render", "imageio_ffmpeg")     # H.264 comes with imageio-ffmpeg
            self.w = iio.get_writer(self.path, fps=float(fps), codec="libx264", quality=7,
                                    pixelformat="yuv420p", macro_block_size=2)
        elif ext == ".gif":
            self.w = iio.get_writer(self.path, mode="I", duration=1000.0 / float(fps), loop=0)
        else:
            raise ValueError(f"animation file '{self.path}': expected an extension .mp4 or "
                             f".gif, got '{ext or '(none)'}'")

    def add(self, img):
        self.w.append_data(img)

    def close(self):
        self.w.close()


def animate(run, path, options=None, progress=True, poll=0.5, idle_timeout=None, **opts):
    """Write an animation of a run to ``path`` (``.mp4`` or ``.gif``); returns `AnimationInfo`.

    Keywords are `DisplayOptions` fields: ``fps`` and ``stride`` set the playback speed and
    which frames are drawn (every ``stride``-th, starting at 0), ``follow=True`` draws a run
    while another process writes it and returns when the writer closes the file (or dies),
    checking every ``poll`` seconds; a file the writer is still creating (missing, locked) is
    waited for (`analysis.render.runread.open_when_ready`); ``idle_timeout`` [s] bounds that
    wait and also stops following after that long without a new frame (None: wait for the
    writer however long it takes).
    """
    o = make_options(options, **opts)
    from .draw import FrameRenderer, color_range_over, range_note
    t0 = time.perf_counter()
    if o.follow and not isinstance(run, RunData):
        # the writer may still be creating the file: wait for it as for its frames
        run, own = open_when_ready(run, poll, idle_timeout), True
    else:
        run, own = _open(run)
    writer = renderer = bar = None
    drawn, times, title = [], [], None
    try:
        if o.follow:
            _wait_first_frame(run, poll, idle_timeout)
            frames = None
        else:
            n = run.n_frames()
            if n == 0:
                raise RunReadError(f"'{run.path}' holds no complete frame")
            frames = list(range(0, n, o.stride))
        cr = o.color_range
        if isinstance(cr, tuple):
            rng = cr
        elif cr == "frame" or (cr is None and o.follow):
            rng = None
        elif cr == "run" and o.follow:
            raise ValueError("display option 'color_range': 'run' needs all frames, which a "
                             "followed run does not have yet; use 'frame' or (low, high)")
        else:
            rng = color_range_over(run, frames, o)
        if rng is None and o.color_by == "diameter":
            rng = color_range_over(run, [], o)
        note = None if isinstance(cr, tuple) else range_note(
            o.color_percentiles, "spheres" if o.color_by == "diameter" else "run")
        renderer = FrameRenderer(run, o, color_range=rng, note=note,
                                 n_frames=None if o.follow else run.n_frames())
        writer = _MovieWriter(path, o.fps, o.size)
        if progress:
            from ballast.runfile.progress import bar as progress_bar
            bar = progress_bar(None if frames is None else len(frames), "frame",
                               desc=f"animate {os.path.basename(os.fspath(path))}",
                               enabled=True)
        for k in (frames if frames is not None else _follow_frames(run, o.stride, poll,
                                                                    idle_timeout)):
            fr = run.frame(k)
            writer.add(renderer.draw(fr))
            drawn.append(k)
            times.append(fr.time)
            if bar is not None:
                bar.update(1)
        if renderer.sphere_bar is not None:
            title = renderer.sphere_bar.GetTitle()
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
        if renderer is not None:
            renderer.close()
        if own:
            run.close()
    return AnimationInfo(os.fspath(path), drawn, o.fps, o.size, time.perf_counter() - t0,
                         times[-1] - times[0] if times else 0.0,
                         None if rng is None else tuple(rng), title)


def _wait_first_frame(run, poll, idle_timeout):
    t = time.monotonic()
    while True:
        run.refresh()
        if run.n_frames() > 0:
            return
        if run.state() != "open":
            raise RunReadError(f"'{run.path}' was closed with no complete frame")
        if idle_timeout is not None and time.monotonic() - t > idle_timeout:
            raise RunReadError(f"'{run.path}': no frame within {idle_timeout} s")
        time.sleep(poll)


def _follow_frames(run, stride, poll, idle_timeout):
    """Yield frame indices 0, stride, 2 stride ... as the writer completes them; stop when the
    writer has closed the file (or died) and every frame is drawn."""
    k = 0
    last_new = time.monotonic()
    while True:
        # the state is read before the frame count: frames counted after the writer is seen
        # closed are all there is
        state = run.state()
        run.refresh()
        n = run.n_frames()
        if k < n:
            last_new = time.monotonic()
        while k < n:
            yield k
            k += stride
        if state != "open":
            return
        if idle_timeout is not None and time.monotonic() - last_new > idle_timeout:
            return
        time.sleep(poll)
