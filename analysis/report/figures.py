"""Writing a finished matplotlib figure as PNG, its layout computed once.

A figure with a layout engine (``layout="constrained"``) is laid out on every
draw, and ``savefig`` draws twice: once without rendering, to lay it out, and
once to render.  :func:`save_figure` lays the figure out once
(``draw_without_rendering``), keeps that layout (the engine set to ``"none"``)
and renders: the same pixels, one layout pass fewer.
"""

from __future__ import annotations

from pathlib import Path

from sumo_net.files import write_figure_png


def save_figure(fig, path: Path, dpi: int = 100) -> Path:
    """Write ``fig`` to ``path`` as PNG atomically (:func:`sumo_net.files.write_figure_png`, which closes it), its
    layout computed once (module docstring)."""
    if fig.get_layout_engine() is not None:
        fig.draw_without_rendering()
        fig.set_layout_engine("none")
    return write_figure_png(fig, path, dpi)
