"""Pictures of the wake: body and wake sheet coloured by mu, vortex lines drawn on the sheet.

The paper's Figs 9-10 show the trace of the shed vorticity, coloured by the dipole intensity mu,
whose iso-lines are the vortex lines. :func:`render` draws the same offscreen with pyvista (EGL
or OSMesa where there is no display: set ``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow``), with
a colour bar in m²/s and a title naming the case, the law and the time.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from diagnostics.rings import vortex_lines
from tbem import __version__

#: Camera views: (position direction from the focus, view-up). "paper": the oblique view of the
#: paper's Figs 9-10, from above and beside the wing, the wake running away from the viewer.
VIEWS = {
    "paper": ((-0.9, 1.1, 1.6), (0.0, 1.0, 0.0)),
    "top": ((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0)),
    "side": ((0.0, 0.0, 1.0), (0.0, 1.0, 0.0)),
    "front": ((-1.0, 0.0, 0.0), (0.0, 1.0, 0.0)),
    "iso": ((-1.0, 1.0, 1.0), (0.0, 1.0, 0.0)),
}
#: Diverging colour map: the sign of mu is the sense of rotation of the rings.
COLORMAP = "coolwarm"


def _grid_mesh(nodes, cell_values):
    """PolyData of a structured grid with mu as cell data: tbem's own writer of the VTK files."""
    import tbem

    return tbem.panel_polydata(nodes, {"mu": np.asarray(cell_values, dtype=float).reshape(-1)})


def _scene(plotter, run, snapshot, *, view: str, clim, title: str | None, lines: bool = True, bar: bool = True):
    import pyvista as pv

    if view not in VIEWS:
        raise ValueError(f"view = {view!r} is unknown: choose one of {sorted(VIEWS)}")
    bar_args = {"title": "mu [m2/s]", "n_labels": 5, "fmt": "%.2f", "vertical": True, "position_x": 0.88,
           "position_y": 0.15, "height": 0.7, "width": 0.06}
    body = _grid_mesh(snapshot.body_nodes, snapshot.body_mu)
    plotter.add_mesh(body, scalars="mu", cmap=COLORMAP, clim=clim, scalar_bar_args=bar_args, show_scalar_bar=bar)
    focus = snapshot.body_nodes.reshape(-1, 3).mean(axis=0)
    if snapshot.num_rows:
        wake = _grid_mesh(snapshot.wake_nodes, snapshot.wake_mu)
        plotter.add_mesh(wake, scalars="mu", cmap=COLORMAP, clim=clim, show_scalar_bar=False, opacity=0.95)
        if lines:
            for _, xyz in vortex_lines(snapshot):
                if len(xyz) >= 2:
                    plotter.add_mesh(pv.lines_from_points(xyz), color="black", line_width=1.5)
        focus = 0.5 * (focus + snapshot.wake_nodes.reshape(-1, 3).mean(axis=0))
    plotter.set_background("white")
    direction, up = (np.asarray(v, dtype=float) for v in VIEWS[view])
    plotter.camera_position = [tuple(focus + direction / np.linalg.norm(direction)), tuple(focus), tuple(up)]
    plotter.reset_camera()  # keeps the view direction, fits body and wake in the frame
    plotter.camera.zoom(1.15)
    text = title if title is not None else f"{run.label}\nt = {snapshot.t:.3f} s (step {snapshot.step})"
    plotter.add_text(text, position="upper_left", font_size=10, color="black")
    # The picture records its versions: the run's solver and the diagnostics that drew it.
    plotter.add_text(f"run: tbem {run.summary.get('tbem_version', '?')}; drawn by tbem-wake {__version__}",
                     position="lower_left", font_size=7, color="gray")


def colour_limits(run) -> tuple[float, float]:
    """Symmetric mu limits over all saved wake and body values: the same colours in every frame."""
    peak = max(float(np.nanmax(np.abs(run.wake["wake_mu"].values))) if run.wake["wake_mu"].size else 0.0,
               float(np.nanmax(np.abs(run.wake["body_mu"].values))))
    peak = peak or 1.0
    return -peak, peak


def _save(plotter, out) -> Path:
    """Screenshot to ``out`` atomically (a reader never sees half a PNG)."""
    import tbem

    out = Path(out)
    with tbem.atomic_path(out) as tmp:
        plotter.screenshot(str(tmp))
    return out


def render(run, out, *, step: int | None = None, view: str = "paper", window=(1600, 900),
           title: str | None = None) -> Path:
    """Write a PNG of one saved step of a :class:`diagnostics.rundir.RunFolder` (atomically)."""
    import pyvista as pv

    snapshot = run.snapshot(step)
    plotter = pv.Plotter(off_screen=True, window_size=[int(window[0]), int(window[1])])
    try:
        _scene(plotter, run, snapshot, view=view, clim=colour_limits(run), title=title)
        return _save(plotter, out)
    finally:
        plotter.close()


def render_pair(runs, out, *, view: str = "paper", window=(2400, 900)) -> Path:
    """One PNG with the last saved step of each run side by side (``tbem-wake compare``)."""
    import pyvista as pv

    plotter = pv.Plotter(off_screen=True, shape=(1, len(runs)), window_size=[int(window[0]), int(window[1])])
    try:
        lows, highs = zip(*(colour_limits(r) for r in runs))
        clim = (min(lows), max(highs))
        for i, run in enumerate(runs):
            plotter.subplot(0, i)
            _scene(plotter, run, run.snapshot(), view=view, clim=clim, title=None, bar=i == len(runs) - 1)
        return _save(plotter, out)
    finally:
        plotter.close()


def animate(run, out, *, view: str = "paper", window=(1280, 720), fps: int = 10) -> Path:
    """Write a GIF (or, with imageio-ffmpeg installed, an MP4) of every saved step, atomically."""
    import pyvista as pv
    import tbem

    out = Path(out)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"animation file {str(out)!r}: the suffix must be .gif or .mp4")
    if suffix == ".mp4":
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            raise ValueError("an .mp4 animation needs imageio-ffmpeg (pip install imageio-ffmpeg); "
                             "write a .gif instead") from None
    clim = colour_limits(run)
    plotter = pv.Plotter(off_screen=True, window_size=[int(window[0]), int(window[1])])
    try:
        with tbem.atomic_path(out) as tmp:
            if suffix == ".gif":
                plotter.open_gif(str(tmp), fps=fps)
            else:
                plotter.open_movie(str(tmp), framerate=fps)
            for step in run.steps():
                plotter.clear()
                _scene(plotter, run, run.snapshot(step), view=view, clim=clim, title=None)
                plotter.write_frame()
            plotter.mwriter.close()
    finally:
        plotter.close()
    return out
