"""Figures as files and bytes that depend only on what is drawn: no software name, no creation date.

`save_figure(figure, stem)` writes ``stem.png`` and ``stem.pdf``; `png_bytes` gives the PNG in
memory (TensorBoard images, the HTML report's data URIs), `image_png_bytes` a rendered picture's pixels.
matplotlib writes no date into a PNG, but its name under ``Software``; a PDF gets ``CreationDate``, ``Producer`` and ``Creator`` unless
they are set to None, and then two runs give the same bytes.

>>> import tempfile
>>> from matplotlib.figure import Figure
>>> figure = Figure(figsize=(2, 1))
>>> _ = figure.add_subplot().plot([0, 1], [1, 0])
>>> with tempfile.TemporaryDirectory() as folder:
...     [path.suffix for path in save_figure(figure, f"{folder}/line")]
['.png', '.pdf']
>>> png_bytes(figure) == png_bytes(figure)
True
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.image import imsave

__all__ = ["PDF_METADATA", "PNG_METADATA", "image_png_bytes", "png_bytes", "save_figure", "save_png"]

PNG_METADATA = {"Software": None}
PDF_METADATA = {"CreationDate": None, "Producer": None, "Creator": None}


def png_bytes(figure: Figure, dpi: int = 150) -> bytes:
    """The figure as PNG bytes (figsize * dpi pixels), without the Software entry."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, metadata=PNG_METADATA)
    return buffer.getvalue()


def image_png_bytes(pixels: np.ndarray) -> bytes:
    """An image (H, W, 3) uint8 as PNG bytes, pixel for pixel, without the Software entry."""
    buffer = io.BytesIO()
    imsave(buffer, pixels, format="png", metadata=PNG_METADATA)
    return buffer.getvalue()


def save_png(figure: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write `figure` as a PNG at `path` (`png_bytes`), its folder made where missing; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(png_bytes(figure, dpi))
    return path


def save_figure(figure: Figure, path_stem: str | Path, dpi: int = 150) -> tuple[Path, Path]:
    """Write `figure` as ``<path_stem>.png`` (at `dpi`) and ``<path_stem>.pdf``, the folder made
    where missing; returns both paths."""
    stem = Path(path_stem)
    png, pdf = stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".pdf")
    save_png(figure, png, dpi)
    figure.savefig(pdf, format="pdf", metadata=PDF_METADATA)
    return png, pdf
