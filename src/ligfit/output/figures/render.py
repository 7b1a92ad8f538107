"""Figures to bytes: PNG (drawn by Pillow from matplotlib's pixels), SVG and PDF, with no
date, so that identical runs give identical files."""

from __future__ import annotations

import io
from collections.abc import Sequence
from typing import Any

import numpy as np

from ...core.constants import DEFAULT_FIGURE_FORMATS
from .style import plain_text, pyplot


def output_text_settings() -> dict[Any, Any]:  # rcParams keys: a Literal type to mypy
    """Text settings of the figures ligfit writes: glyphs drawn without hinting (``text.hinting``
    ``no_hinting``), unless the caller has set ``text.hinting`` themselves.

    matplotlib 3.11 lays out and renders text glyph by glyph; FreeType's hinting of each
    glyph was a third of the text time and 10 % of all drawing time of an output set
    (at 90-110 dpi the unhinted glyphs look the same to the eye).
    """
    import matplotlib

    if matplotlib.rcParams["text.hinting"] != matplotlib.rcParamsOrig["text.hinting"]:
        return {}
    return {"text.hinting": "no_hinting"}


#: zlib level of the PNG figures: 3 writes them in 60 % of the time of zlib's default (6),
#: and no larger, on the demo's figures (flat colours and thin lines compress alike).
PNG_COMPRESS_LEVEL = 3


def png_bytes(fig: Any, dpi: float) -> bytes:
    """A figure as PNG bytes, drawn with ``savefig`` (the caller's savefig settings apply).

    Written as RGB when every pixel is opaque (a quarter less to compress than matplotlib's
    RGBA, and a smaller file), else as RGBA; at :data:`PNG_COMPRESS_LEVEL`; the same pixels
    and resolution (pHYs) as ``savefig(format="png")``, no date.
    """
    import matplotlib
    from PIL import Image, PngImagePlugin

    raw = io.BytesIO()
    fig.savefig(raw, format="rgba", dpi=dpi)
    data = raw.getvalue()
    renderer = getattr(fig.canvas, "renderer", None)
    w, h = (int(renderer.width), int(renderer.height)) if renderer is not None else (0, 0)
    if w * h * 4 != len(data):  # not the Agg canvas that drew it: matplotlib's own PNG
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    img = Image.frombuffer("RGBA", (w, h), data, "raw", "RGBA", 0, 1)
    if np.frombuffer(data, np.uint8)[3::4].min() == 255:
        img = img.convert("RGB")
    info = PngImagePlugin.PngInfo()
    info.add_text("Software", f"Matplotlib version{matplotlib.__version__}, "
                  "https://matplotlib.org/")
    buf = io.BytesIO()
    img.save(buf, format="png", pnginfo=info, dpi=(dpi, dpi),
             compress_level=PNG_COMPRESS_LEVEL)
    return buf.getvalue()


@plain_text
def save(ax_or_fig: Any, stem: str,
         formats: Sequence[str] = DEFAULT_FIGURE_FORMATS) -> dict[str, bytes]:
    """Render a figure to bytes in each of ``formats`` (closing it).

    The figure is laid out once, by the first format drawn; the other formats reuse that
    layout (the layout engine is switched off after the first draw), so a figure asked for
    in PNG, SVG and PDF is not laid out three times.  The bytes depend only on the figure:
    SVG ids come from a fixed ``svg.hashsalt`` and no file carries a date, so identical runs
    give identical files.
    """
    plt = pyplot()
    fig = ax_or_fig.figure if hasattr(ax_or_fig, "figure") and not hasattr(ax_or_fig, "savefig") \
        else ax_or_fig
    import matplotlib  # already loaded by pyplot()

    out = {}
    meta: dict[str, Any] = {"svg": {"Date": None},
                            "pdf": {"CreationDate": None, "ModDate": None}}
    # SVG text stays text: editable in Inkscape/Illustrator, and much faster to write
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "ligfit",
                                "pdf.fonttype": 42, **output_text_settings()}):
        for k, ext in enumerate(formats):
            if k == 1:
                fig.set_layout_engine("none")  # keep the layout the first draw computed
            if ext == "png":
                out[f"{stem}.png"] = png_bytes(fig, 110)
                continue
            buf = io.BytesIO()
            fig.savefig(buf, format=ext, dpi=110, metadata=meta[ext])
            out[f"{stem}.{ext}"] = buf.getvalue()
    plt.close(fig)
    return out
