"""Registers `mtaps animate` (orchestrator/views/animate.py) with the `mtaps` parser."""

from __future__ import annotations

import argparse
import sys

from orchestrator.errors import EXIT_OK, UsageError


def _cmd_animate(args: argparse.Namespace) -> int:
    from orchestrator.views.animate import AnimationError, RenderOptions, render
    from orchestrator.views.geometry import GeometryError

    try:
        options = RenderOptions(
            fps=args.fps,
            speed=args.speed,
            view=args.view,
            start=args.start,
            end=args.end,
            dpi=args.dpi,
            progress=not args.quiet and sys.stderr.isatty(),
        )
        info = render(args.results, args.out, options)
    except (AnimationError, GeometryError) as exc:
        raise UsageError(str(exc)) from None
    w, h = info.size
    print(
        f"{info.frames} frames ({w}x{h} px, t = {info.span[0]:g}..{info.span[1]:g} s) in "
        f"{info.path.resolve()} ({info.seconds:.1f} s)"
    )
    return EXIT_OK


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "animate",
        help="draw recorded runs as a 3D animation (GIF, MP4) or a still (PNG)",
        description=(
            "Draw each results folder (recorded with `mtaps run ... --record-geometry`) as a "
            "3D panel, side by side on one time axis: the ship's deck, the jib, the hoist "
            "rope, the four taglines coloured by tension within their band, the hook or ASPD "
            "and the beam, with the time and the four swing angles. Headless (matplotlib "
            "Agg). GIF through Pillow, MP4 through ffmpeg (when matplotlib finds it), PNG: "
            "one still at --start. Exit 2, one line, nothing written, for a folder without "
            "geometry or with files `mtaps run` did not write (non-finite or far-off values, "
            "times that do not increase, a bad manifest), an unknown format, an --out it "
            "cannot write, or options out of range (at most 36 000 frames, 12 panels, 40 Mpx "
            "a frame)."
        ),
    )
    p.add_argument("results", nargs="+", metavar="RESULTS_DIR", help="results folder(s)")
    p.add_argument("--out", required=True, metavar="FILE", help="FILE.gif, FILE.mp4 or FILE.png")
    p.add_argument(
        "--fps", type=float, default=10.0, help="video frames per second, up to 100 (default: 10)"
    )
    p.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="simulated seconds per video second (default: 1, real time)",
    )
    p.add_argument("--view", choices=("iso", "side", "top"), default="iso", help="default: iso")
    p.add_argument("--start", type=float, metavar="S", help="first simulated second drawn")
    p.add_argument("--end", type=float, metavar="S", help="last simulated second drawn")
    p.add_argument("--dpi", type=float, default=80.0, help="pixels per inch, 10-600 (default: 80)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_animate, extra="sim")
