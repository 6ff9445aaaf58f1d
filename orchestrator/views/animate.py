"""`mtaps animate`: a headless 3D picture of recorded runs (matplotlib, Agg backend).

Draws, per results folder (a panel each, side by side, labelled with the scenario name):
the ship's deck outline, the jib (O2 -> D, the F arm from E, the lateral arms to S and N),
the hoist rope D -> hook/ASPD pin, the four taglines from their anchors F, S, N, K coloured by
tension within their band (one colour bar: the band's low edge F_s - delta, the pretension
F_s, the high edge F_s + delta; below/above the band in the bar's end colours), the hook (a
dot) or the ASPD (its box) and the beam, with the time and the four swing angles (deg) as
text. Detached taglines (a run without control) are not drawn and the panel says so.

Decisions (a crane engineer's, documented for the user):
- Frames are sampled from the record at `fps` frames per second of video, `speed` simulated
  seconds per video second; each frame shows the recorded sample nearest its time (no
  interpolation: what is drawn is a state the plant was in). Long runs are thereby
  subsampled to the frame rate.
- Several folders share one time axis: the span common to all of them (a note on stderr says
  when a longer run is cut), each frame showing every run at the same time.
- One set of axis limits for all panels and the whole animation (from every recorded point),
  equal scale on x, y, z: motion and the size of the swing compare directly; nothing is
  exaggerated (a 1 deg swing of the rig's 1.2 m rope is 2 cm).
- The deck is an outline in the ship's x-y plane through O1 sized from the jib's reach (for
  orientation, not the vessel's dimensions).
- GIF through Pillow, frames quantized to one palette taken from the first frame (it holds
  the whole colour bar) so colours do not flicker; MP4 through matplotlib's ffmpeg writer
  when matplotlib finds ffmpeg (`AnimationError` otherwise); PNG: one still at `start`.

`frame_data(geometry, t)` is the pure part (arrays of what a frame shows); `Panel.update`
puts them into the artists; `render` loops and writes.

Every option and the size of what it asks for is checked before anything is drawn (fps up to
MAX_FPS, dpi in DPI_RANGE, at most MAX_FRAMES frames, MAX_PANELS panels and MAX_PIXELS a
frame), and the picture is written to a hidden file beside --out, renamed onto it when
complete: a refused or failed render leaves no file (no 0-byte GIF) and an --out it cannot
write is one line before the first frame.
"""

from __future__ import annotations

import math
import os
import secrets
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from orchestrator.views.geometry import Geometry, load_geometry

#: elevation, azimuth (deg) of each view: iso, side (looking along +y at the x-z plane),
#: top (looking down)
VIEWS = {"iso": (22.0, -58.0), "side": (0.0, -90.0), "top": (90.0, -90.0)}
FORMATS = (".gif", ".mp4", ".png")
#: one panel's size and the colour bar's strip, inches (x dpi = pixels)
PANEL_IN = (4.8, 4.0)
COLORBAR_IN = 0.8
#: the tension colours: low edge blue, pretension green, high edge red (every one visible on
#: the white panes, unlike a diverging map's pale middle); below / above the band
BAND_COLOURS = ("#2b50d6", "#1f9e4a", "#d62828")
UNDER, OVER = "#0b0b40", "#ff00ff"
#: the GIF's palette size (one palette for all frames)
GIF_COLORS = 255
#: the limits of what a render may ask for: a GIF's frame lasts at least 10 ms (100 fps);
#: 36 000 frames is an hour of video at 10 fps (a 200 s run at the default 10 fps is 2001);
#: 40 Mpx a frame is 10 panels at 300 dpi (the default, one panel at 80 dpi, is 0.13 Mpx)
MAX_FPS = 100.0
DPI_RANGE = (10.0, 600.0)
MAX_FRAMES = 36_000
MAX_PANELS = 12
MAX_PIXELS = 40_000_000
TAGLINE_ANCHORS = ("F", "S", "N", "K")
JIB_LINES = (("O2", "D"), ("E", "F"), ("H", "M_S", "S"), ("H", "M_N", "N"))
#: the ASPD box's 12 edges, as corner indices of (+-1, +-1, +-1) in binary order
_BOX_EDGES = (
    (0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)
)  # fmt: skip
_CORNERS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


class AnimationError(ValueError):
    """Inputs `mtaps animate` cannot use (one line: what and how to fix it)."""


def frame_size(n_panels: int, dpi: float) -> tuple[int, int]:
    """The picture's size in pixels (width, height) for `n_panels` panels at `dpi`: inches
    times dpi, cut to whole pixels as matplotlib's Agg canvas does."""
    return int((n_panels * PANEL_IN[0] + COLORBAR_IN) * dpi), int(PANEL_IN[1] * dpi)


def common_span(geoms: Sequence[Geometry]) -> tuple[float, float]:
    """The time span every record covers."""
    return max(float(g.time[0]) for g in geoms), min(float(g.time[-1]) for g in geoms)


def frame_count(t0: float, t1: float, fps: float, speed: float) -> float:
    """How many frames frame_times gives (a float: inf when the span is too long for it)."""
    intervals = (t1 - t0) / (speed / fps) + 1e-9
    return math.floor(intervals) + 1.0 if math.isfinite(intervals) else math.inf


def frame_times(t0: float, t1: float, fps: float, speed: float) -> np.ndarray:
    """Simulated time of each frame: t0, t0 + speed / fps, ... up to t1 (both included when
    the span is a whole number of frame intervals)."""
    dt = speed / fps
    n = math.floor((t1 - t0) / dt + 1e-9) + 1
    return t0 + dt * np.arange(max(n, 1))


def sample_at(time_s: np.ndarray, t: float) -> int:
    """Index of the recorded sample nearest `t` (the earlier one on a tie)."""
    i = int(np.searchsorted(time_s, t))
    if i <= 0:
        return 0
    if i >= len(time_s):
        return len(time_s) - 1
    return i if time_s[i] - t < t - time_s[i - 1] else i - 1


def deck_outline(geom: Geometry, i: int) -> np.ndarray:
    """The deck's outline at sample `i`: a closed rectangle (5, 3) in the ship's x-y plane
    through O1, from 0.15 R aft to 1.05 R forward and 0.35 R to each side, R the jib's reach
    (the farthest jib point from O2 along the ship's x at t0)."""
    o1 = geom.point("O1")[i]
    e1, e2 = geom.point("ship_e1")[i], geom.point("ship_e2")[i]
    reach = _reach(geom)
    pts = [(-0.15, -0.35), (1.05, -0.35), (1.05, 0.35), (-0.15, 0.35), (-0.15, -0.35)]
    return np.array([o1 + reach * (a * e1 + b * e2) for a, b in pts])


def _reach(geom: Geometry) -> float:
    e1 = geom.point("ship_e1")[0]
    o1 = geom.point("O1")[0]
    names = ("D", "F", "S", "N", "K")
    return max(1e-3, max(float((geom.point(n)[0] - o1) @ e1) for n in names))


def tension_cmap() -> Any:
    """The taglines' colour map over the band fraction (0 low edge, 0.5 F_s, 1 high edge)."""
    from matplotlib.colors import LinearSegmentedColormap

    cmap = LinearSegmentedColormap.from_list("tension_band", BAND_COLOURS)
    return cmap.with_extremes(under=UNDER, over=OVER)


def tension_fraction(tension: np.ndarray, bands: Sequence[Any]) -> np.ndarray:
    """Where each tension lies in its band: 0 at F_s - delta, 0.5 at F_s, 1 at F_s + delta
    (below 0, above 1 outside it; NaN without a band)."""
    out = np.full(len(tension), np.nan)
    for j, band in enumerate(bands):
        if band is not None and band[1] > band[0]:
            out[j] = (tension[j] - band[0]) / (band[1] - band[0])
    return out


def frame_data(geom: Geometry, t: float) -> dict[str, Any]:
    """What one panel shows at simulated time `t` (the sample nearest it), in the inertial
    frame, m: "time", "index", "deck" (5, 3), "jib" (list of (k, 3) polylines), "anchors"
    (4, 3), "hoist" (2, 3), "taglines" (4, 2, 3: anchor -> attachment), "attached",
    "tension" (4,) N, "fraction" (4,) within the band, "hook" (3,), "aspd" (box edges as
    (36, 3) with NaN rows between edges, or None for a hook), "beam" ((2, 3) top -> bottom,
    or None), "angles_deg" (4,: theta1, psi1, theta2, psi2), "name"."""
    i = sample_at(geom.time, t)

    def p(name: str) -> np.ndarray:
        return np.array([geom.data[f"{name}_{c}"][i] for c in "xyz"])

    meta = geom.meta
    tension = np.array([geom.data[f"tension_{j}"][i] for j in range(1, 5)])
    taglines = np.array([[p(a), p(f"attach_{j}")] for j, a in enumerate(TAGLINE_ANCHORS, 1)])
    aspd = None
    w = float(meta.get("aspd_half_width_m") or 0.0)
    if meta.get("suspension") == "aspd" and w > 0:
        axes = np.column_stack([p("aspd_e1"), p("aspd_e2"), p("aspd_e3")])
        corners = p("aspd") + (w * _CORNERS) @ axes.T
        rows = []
        for a, b in _BOX_EDGES:
            rows += [corners[a], corners[b], [np.nan] * 3]
        aspd = np.array(rows)
    beam = None
    if meta.get("payload") == "sbp" and np.isfinite(p("beam_top")).all():
        beam = np.array([p("beam_top"), p("beam_bottom")])
    return {
        "name": geom.name,
        "time": float(geom.time[i]),
        "index": i,
        "deck": deck_outline(geom, i),
        "jib": [np.array([p(n) for n in line]) for line in JIB_LINES],
        "anchors": np.array([p(a) for a in TAGLINE_ANCHORS]),
        "hoist": np.array([p("D"), p("hoist_end")]),
        "taglines": taglines,
        "attached": bool(meta.get("taglines_attached", True)),
        "tension": tension,
        "fraction": tension_fraction(tension, meta.get("tension_bands_N") or [None] * 4),
        "hook": p("aspd"),
        "aspd": aspd,
        "beam": beam,
        "angles_deg": np.degrees([geom.data[a][i] for a in ("theta1", "psi1", "theta2", "psi2")]),
    }


def bounds(geoms: Sequence[Geometry]) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper corner of a cube-ish box around every recorded point of every run
    (deck outline included at the first and last sample), with a 5 % margin."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in geoms:
        for name in ("O2", "D", "F", "S", "N", "K", "hoist_end", "aspd", "beam_bottom"):
            pts = g.point(name)
            pts = pts[np.isfinite(pts).all(axis=1)]
            if len(pts):
                lo, hi = np.minimum(lo, pts.min(axis=0)), np.maximum(hi, pts.max(axis=0))
        for i in (0, len(g.time) - 1):
            deck = deck_outline(g, i)
            lo, hi = np.minimum(lo, deck.min(axis=0)), np.maximum(hi, deck.max(axis=0))
    margin = 0.05 * float(np.max(hi - lo))
    return lo - margin, hi + margin


def _label(frame: dict[str, Any]) -> str:
    th1, ps1, th2, ps2 = frame["angles_deg"]
    text = (
        f"t = {frame['time']:7.2f} s\n"
        f"θ1 {th1:+6.2f}°  ψ1 {ps1:+6.2f}°\n"
        f"θ2 {th2:+6.2f}°  ψ2 {ps2:+6.2f}°"
    )
    if not frame["attached"]:
        text += "\ntaglines detached"
    return text


class Panel:
    """One run's 3D axes and its artists (by name: "deck", "jib_0".., "hoist", "tagline_1"..,
    "anchors", "hook", "aspd", "beam", "text"), updated in place frame by frame."""

    def __init__(self, ax: Any, title: str, lo: np.ndarray, hi: np.ndarray, view: str) -> None:
        self.ax = ax
        self.cmap = tension_cmap()
        ax.set_title(title, fontsize=9)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_zlim(lo[2], hi[2])
        ax.set_box_aspect(tuple(hi - lo), zoom=1.1)
        ax.view_init(*VIEWS[view])
        ax.set_xlabel("x0 (m)", fontsize=7, labelpad=-8)
        ax.set_ylabel("y0 (m)", fontsize=7, labelpad=-8)
        ax.set_zlabel("z0 (m)", fontsize=7, labelpad=-8)
        ax.tick_params(labelsize=6, pad=-3)
        hidden = {"side": "y", "top": "z"}.get(view)  # the axis the view looks along
        if hidden:
            getattr(ax, f"set_{hidden}ticks")([])
            getattr(ax, f"set_{hidden}label")("")
        nan = [np.nan]
        a: dict[str, Any] = {}
        (a["deck"],) = ax.plot(nan, nan, nan, color="#7a5c3a", lw=1.2)
        for k in range(len(JIB_LINES)):
            (a[f"jib_{k}"],) = ax.plot(nan, nan, nan, color="#444444", lw=2.2)
        (a["anchors"],) = ax.plot(nan, nan, nan, ls="", marker="o", ms=2.5, color="#444444")
        (a["hoist"],) = ax.plot(nan, nan, nan, color="black", lw=0.9)
        for j in range(1, 5):
            (a[f"tagline_{j}"],) = ax.plot(nan, nan, nan, lw=1.6)
        (a["hook"],) = ax.plot(nan, nan, nan, ls="", marker="o", ms=4, color="black")
        (a["aspd"],) = ax.plot(nan, nan, nan, color="#2f6f4f", lw=1.2)
        (a["beam"],) = ax.plot(nan, nan, nan, color="#d08a00", lw=3.0, solid_capstyle="butt")
        a["text"] = ax.text2D(0.02, 0.98, "", transform=ax.transAxes, fontsize=7,
                              va="top", family="monospace")  # fmt: skip
        for artist in a.values():
            artist.set_animated(True)
        self.artists = a

    def update(self, frame: dict[str, Any]) -> None:
        a = self.artists
        _set(a["deck"], frame["deck"])
        for k, line in enumerate(frame["jib"]):
            _set(a[f"jib_{k}"], line)
        _set(a["anchors"], frame["anchors"])
        _set(a["hoist"], frame["hoist"])
        for j in range(1, 5):
            line = a[f"tagline_{j}"]
            line.set_visible(frame["attached"])
            _set(line, frame["taglines"][j - 1])
            f = frame["fraction"][j - 1]
            line.set_color(self.cmap(f) if np.isfinite(f) else "grey")
        if frame["aspd"] is None:
            _set(a["hook"], frame["hook"][None, :])
            a["aspd"].set_visible(False)
        else:
            _set(a["aspd"], frame["aspd"])
            a["hook"].set_visible(False)
        if frame["beam"] is None:
            a["beam"].set_visible(False)
        else:
            _set(a["beam"], frame["beam"])
        a["text"].set_text(_label(frame))


def _set(line: Any, pts: np.ndarray) -> None:
    line.set_data_3d(pts[:, 0], pts[:, 1], pts[:, 2])


@dataclass
class Figure:
    """The matplotlib figure of a render: its panels, one per run."""

    fig: Any
    panels: list[Panel]
    geoms: list[Geometry]
    _background: Any = None

    def draw(self, t: float) -> None:
        """Show time `t`: the static parts (axes, panes, titles, colour bar) are drawn once and
        kept as a background; each frame restores it and draws only the moving artists
        (blitting: 3 to 4 times faster than a full 3D redraw)."""
        canvas = self.fig.canvas
        if self._background is None:
            canvas.draw()  # the artists are animated: this draws everything else
            self._background = canvas.copy_from_bbox(self.fig.bbox)
        canvas.restore_region(self._background)
        for panel, geom in zip(self.panels, self.geoms, strict=True):
            panel.update(frame_data(geom, t))
            for artist in panel.artists.values():
                panel.ax.draw_artist(artist)


def build_figure(geoms: Sequence[Geometry], view: str = "iso", dpi: float = 80) -> Figure:
    """The figure: a 3D panel per run, side by side, and the tension colour bar."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure as MplFigure

    if view not in VIEWS:
        raise AnimationError(f"--view must be one of {', '.join(VIEWS)}, not {view!r}")
    n = len(geoms)
    width, height = n * PANEL_IN[0] + COLORBAR_IN, PANEL_IN[1]
    fig = MplFigure(figsize=(width, height), dpi=dpi)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    FigureCanvasAgg(fig)
    lo, hi = bounds(geoms)
    panels = []
    for k, g in enumerate(geoms):
        ax = fig.add_axes(
            (k * PANEL_IN[0] / width, 0.0, PANEL_IN[0] / width, 0.94), projection="3d"
        )
        panels.append(Panel(ax, g.name, lo, hi, view))
    cax = fig.add_axes(((n * PANEL_IN[0] + 0.12) / width, 0.15, 0.12 / width, 0.7))
    sm = ScalarMappable(norm=Normalize(0.0, 1.0), cmap=panels[0].cmap)
    bar = fig.colorbar(sm, cax=cax, extend="both", ticks=[0.0, 0.5, 1.0])
    bar.ax.set_yticklabels(["F_s − δ", "F_s", "F_s + δ"], fontsize=6)
    bar.set_label("tagline tension in its band", fontsize=6)
    return Figure(fig, panels, list(geoms))


@dataclass
class RenderInfo:
    """What `render` wrote: frames, pixel size, the simulated span, wall seconds."""

    path: Path
    frames: int
    size: tuple[int, int]
    span: tuple[float, float]
    seconds: float


def _check_out(out: Path) -> str:
    ext = out.suffix.lower()
    if ext not in FORMATS:
        raise AnimationError(
            f"--out {out}: unknown format {ext or '(no extension)'!r}; use .gif, .mp4 or .png"
        )
    if ext == ".mp4":
        from matplotlib import animation

        if not animation.writers.is_available("ffmpeg"):
            raise AnimationError(
                f"--out {out}: MP4 needs ffmpeg and matplotlib finds none (install ffmpeg "
                "or set matplotlib's animation.ffmpeg_path); write a .gif instead"
            )
    return ext


@dataclass(frozen=True)
class RenderOptions:
    """How `render` draws: `fps` frames per video second, `speed` simulated seconds per video
    second, the `view` (one of VIEWS), the simulated span `start`..`end` (None: where the runs
    begin or end), `dpi` pixels per inch, and a progress bar or not."""

    fps: float = 25.0
    speed: float = 1.0
    view: str = "iso"
    start: float | None = None
    end: float | None = None
    dpi: float = 80
    progress: bool = False


def render(
    folders: Sequence[str | Path], out: str | Path, options: RenderOptions = RenderOptions()
) -> RenderInfo:
    """Draw the runs in `folders` side by side into `out` (.gif, .mp4, or .png: one still at
    `options.start`). Raises AnimationError or orchestrator.views.geometry.GeometryError (one
    line) for input it cannot use."""
    out = Path(out)
    ext = _check_out(out)
    _check_options(options)
    _check_size(len(folders), options.dpi)
    geoms = [load_geometry(f) for f in folders]
    t0, t1 = _span(geoms, options.start, options.end)
    if ext != ".png":
        _check_frames(frame_count(t0, t1, options.fps, options.speed), options)
    times = frame_times(t0, t1, options.fps, options.speed) if ext != ".png" else np.array([t0])
    partial = _reserve(out, ext)
    try:
        figure = build_figure(geoms, options.view, options.dpi)
        began = time.perf_counter()
        try:
            _write(figure, times, partial, ext, options)
        except OSError as exc:
            raise AnimationError(f"--out {out}: cannot write it: {exc.strerror or exc}") from None
        os.replace(partial, out)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    size = frame_size(len(geoms), options.dpi)
    return RenderInfo(out, len(times), size, (t0, t1), time.perf_counter() - began)


def _reserve(out: Path, ext: str) -> Path:
    """A new hidden file beside `out` (same extension: ffmpeg reads the format from it) that
    the render writes and then renames onto `out`: AnimationError now if it cannot be made."""
    if out.is_dir():
        raise AnimationError(f"--out {out}: is a folder; name a {ext} file")
    if out.parent.exists() and not out.parent.is_dir():
        raise AnimationError(f"--out {out}: {out.parent} is not a folder")
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        partial = out.parent / f".{out.stem}.{secrets.token_hex(4)}.partial{ext}"
        os.close(os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    except OSError as exc:
        raise AnimationError(f"--out {out}: cannot write there: {exc.strerror or exc}") from None
    return partial


def _check_size(panels: int, dpi: float) -> None:
    """One to MAX_PANELS panels and at most MAX_PIXELS a frame (AnimationError if not)."""
    if panels < 1:
        raise AnimationError("no results folder to draw")
    if panels > MAX_PANELS:
        raise AnimationError(
            f"{panels} results folders: at most {MAX_PANELS} panels side by side are drawn"
        )
    w, h = frame_size(panels, dpi)
    if w * h > MAX_PIXELS:
        raise AnimationError(
            f"--dpi {dpi:g}: {panels} panel(s) would be {w}x{h} px, more than the "
            f"{MAX_PIXELS / 1e6:g} Mpx a frame may have (lower --dpi)"
        )


def _check_frames(n: float, options: RenderOptions) -> None:
    if n > MAX_FRAMES:
        shown = "too many" if not math.isfinite(n) else f"{n:.6g}"
        raise AnimationError(
            f"--fps {options.fps:g} / --speed {options.speed:g}: {shown} frames, more than the "
            f"{MAX_FRAMES} a render may have (lower --fps, raise --speed or shorten "
            "--start/--end)"
        )


def _check_options(options: RenderOptions) -> None:
    """fps in (0, MAX_FPS], speed finite and > 0, dpi in DPI_RANGE, start and end finite if
    given, the view one of VIEWS (AnimationError if not)."""
    fps, speed, dpi, view = options.fps, options.speed, options.dpi, options.view
    if not (math.isfinite(fps) and 0 < fps <= MAX_FPS):
        raise AnimationError(f"--fps must be a number in (0, {MAX_FPS:g}], got {fps}")
    if not (math.isfinite(speed) and speed > 0):
        raise AnimationError(f"--speed must be a finite number > 0, got {speed}")
    if not (math.isfinite(dpi) and DPI_RANGE[0] <= dpi <= DPI_RANGE[1]):
        raise AnimationError(
            f"--dpi must be a number in [{DPI_RANGE[0]:g}, {DPI_RANGE[1]:g}], got {dpi}"
        )
    for flag, value in (("--start", options.start), ("--end", options.end)):
        if value is not None and not math.isfinite(value):
            raise AnimationError(f"{flag} must be a finite number of seconds, got {value}")
    if view not in VIEWS:
        raise AnimationError(f"--view must be one of {', '.join(VIEWS)}, not {view!r}")


def _span(geoms: Sequence[Geometry], start: float | None, end: float | None) -> tuple[float, float]:
    """The simulated span to draw: the one all runs share (a note on stderr when a longer
    run is cut), within `start`..`end`."""
    t0, t1 = common_span(geoms)
    longest = max(float(g.time[-1]) for g in geoms)
    if longest > t1 + 1e-9:
        print(f"mtaps animate: drawing the span all runs share, to t = {t1:g} s", file=sys.stderr)
    t0 = t0 if start is None else max(t0, start)
    t1 = t1 if end is None else min(t1, end)
    if t1 < t0:
        raise AnimationError(f"--start/--end: nothing recorded between {t0:g} s and {t1:g} s")
    return t0, t1


def _write(figure: Figure, times: np.ndarray, out: Path, ext: str, options: RenderOptions) -> None:
    """Draw the frames into `out` as its extension says, with a progress bar if asked."""
    from tqdm import tqdm

    bar = tqdm(
        total=len(times), unit="frame", desc=out.name, disable=not options.progress, leave=False
    )
    try:
        if ext == ".png":
            from PIL import Image

            figure.draw(float(times[0]))
            Image.fromarray(_rgb(figure).copy()).save(out)
            bar.update(1)
        elif ext == ".gif":
            _write_gif(figure, times, out, options.fps, bar)
        else:
            _write_mp4(figure, times, out, options.fps, options.dpi, bar)
    finally:
        bar.close()


def _rgb(figure: Figure) -> np.ndarray:
    return np.asarray(figure.fig.canvas.buffer_rgba())[:, :, :3]


def _write_gif(figure: Figure, times: np.ndarray, out: Path, fps: float, bar: Any) -> None:
    """Pillow GIF, written frame by frame as it is drawn (memory stays one frame, not the
    whole film: 1200 frames held for Pillow's save_all took 0.7 GB): every frame mapped onto
    the first frame's palette (no dithering) and only the rectangle that changed since the
    previous frame stored, drawn over it (what save_all does too)."""
    from PIL import GifImagePlugin, Image, ImageChops

    duration = max(10, round(1000.0 / fps))
    palette = previous = None
    with out.open("wb") as fp:
        for t in times:
            figure.draw(float(t))
            im = Image.fromarray(_rgb(figure).copy())
            if palette is None:
                palette = im.quantize(colors=GIF_COLORS, method=Image.Quantize.MEDIANCUT)
            frame = im.quantize(palette=palette, dither=Image.Dither.NONE)
            if previous is None:
                header, _ = GifImagePlugin.getheader(frame, info={"loop": 0, "duration": duration})
                fp.write(b"".join(header))
                box: tuple[int, int, int, int] | None = (0, 0, *frame.size)
            else:
                box = ImageChops.difference(frame.convert("L"), previous.convert("L")).getbbox()
                box = box or (0, 0, 1, 1)  # unchanged: one pixel, to keep the frame and its time
            part = frame.crop(box)
            for chunk in GifImagePlugin.getdata(part, offset=box[:2], duration=duration):
                fp.write(chunk)
            previous = frame
            bar.update(1)
        fp.write(b";")


def _write_mp4(
    figure: Figure, times: np.ndarray, out: Path, fps: float, dpi: float, bar: Any
) -> None:
    from matplotlib import animation

    writer = animation.FFMpegWriter(fps=fps, codec="libx264", extra_args=["-pix_fmt", "yuv420p"])
    with writer.saving(figure.fig, str(out), dpi):
        for t in times:
            figure.draw(float(t))
            writer.grab_frame()
            bar.update(1)
