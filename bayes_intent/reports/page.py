"""The demo's index page: stages of figures, tables and notes in one self-contained HTML file.

The demo (`bayes_intent.demo`) computes; this module only renders. A `Stage` is what one step
of the main job hands over; `render_page` lays the stages out with the timings and the saved
files, with every figure embedded as a base64 PNG so the page opens anywhere. Figures are
plain `matplotlib.figure.Figure` objects (`new_figure`), so rendering leaves pyplot alone.
"""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from matplotlib.figure import Figure

__all__ = ["CSS", "Stage", "label_strip", "new_figure", "png_base64", "render_page"]


def png_base64(fig: Figure) -> str:
    """A matplotlib figure as a base64 PNG, the ``src`` of an embedded image after its prefix.

    Parameters
    ----------
    fig : matplotlib.figure.Figure

    Returns
    -------
    str
        Base64 text of the PNG (90 dpi, tight bounding box).

    Examples
    --------
    >>> fig, ax = new_figure(1, 1, size=(2.0, 1.0))
    >>> png_base64(fig)[:8]
    'iVBORw0K'
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def new_figure(*shape: int, size: tuple[float, float] = (8.0, 3.2)) -> tuple[Figure, Any]:
    """A figure and its (rows, columns) array of axes, outside pyplot.

    A plain `matplotlib.figure.Figure`: making the page's figures neither switches the
    user's pyplot backend nor fills pyplot's figure registry.

    Parameters
    ----------
    *shape : int
        Rows and columns of axes.
    size : (float, float)
        Width and height in inches.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axes : ndarray of Axes, shape (rows, columns)

    Examples
    --------
    >>> fig, ax = new_figure(2, 1)
    >>> ax.shape
    (2, 1)
    """
    fig = Figure(figsize=size)
    return fig, fig.subplots(*shape, squeeze=False)


def label_strip(ax: Any, labels: Any, rate: float, names: list[str]) -> None:
    """Frame labels as a coloured strip over time on ``ax``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    labels : array-like of shape (n_frames,)
    rate : float
        Frames per second (the strip's x axis is in seconds).
    names : list of str
        Label names in colour order (``tab10``); labels not in it are left blank.

    Examples
    --------
    >>> fig, ax = new_figure(1, 1)
    >>> label_strip(ax[0, 0], ["a", "a", "b"], 10.0, ["a", "b"])
    """
    codes = np.array([names.index(str(v)) if str(v) in names else -1 for v in labels])
    ax.imshow(
        np.ma.masked_less(codes, 0)[None, :],
        aspect="auto",
        cmap="tab10",
        vmin=0,
        vmax=9,
        extent=(0, len(codes) / rate, 0, 1),
        interpolation="nearest",
    )
    ax.set_yticks([])


@dataclass
class Stage:
    """What one stage of the demo hands to the page: figures (JSON), images, tables, notes.

    Attributes
    ----------
    title : str
        The section's heading.
    figures : dict
        Plain JSON values: what ``results.json`` holds for the stage.
    images : dict of str to str
        Caption to base64 PNG (`png_base64`).
    tables : list of (caption, header, rows)
        Cells are text; they are escaped on the page.
    notes : list of str
        HTML paragraphs, escaped where they are made (they may hold ``<b>``).
    links : dict of str to str
        Text to a path relative to the page.

    Examples
    --------
    >>> Stage("Fit").title
    'Fit'
    """

    title: str
    figures: dict[str, Any] = field(default_factory=dict)
    images: dict[str, str] = field(default_factory=dict)
    tables: list[tuple[str, list[str], list[list[str]]]] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    links: dict[str, str] = field(default_factory=dict)


CSS = """body{font-family:system-ui,sans-serif;max-width:60rem;margin:2rem auto;padding:0 1rem;
color:#222}h1{font-size:1.6rem}h2{font-size:1.2rem;border-bottom:1px solid #ccc;margin-top:2rem}
table{border-collapse:collapse;margin:.5rem 0;font-size:.9rem}td,th{border:1px solid #ccc;
padding:.2rem .5rem;text-align:right}td:first-child,th:first-child{text-align:left}
figure{margin:.5rem 0}img{max-width:100%}figcaption{font-size:.85rem;color:#555}"""


def render_page(stages: list[Stage], summary: dict[str, Any]) -> str:
    """The self-contained index page of the stages.

    Parameters
    ----------
    stages : list of Stage
        In page order; each becomes a section with its notes, tables, images and links.
    summary : dict
        ``description`` (str), ``seconds`` (stage name to seconds) and ``models`` (relative
        paths of the saved models).

    Returns
    -------
    str
        One HTML document; figures are embedded, so the file needs nothing beside it except
        the files it links to.

    Examples
    --------
    >>> st = Stage("A stage", notes=["a note"])
    >>> text = render_page([st], {"description": "d", "seconds": {"fit": 1.0}, "models": []})
    >>> text.startswith("<!DOCTYPE html>") and "<h2>A stage</h2>" in text
    True
    """
    e = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en">',
        "<head>",
        '<meta charset="utf-8">',
        "<title>bayes_intent demo</title>",
        f"<style>{CSS}</style>",
        "</head>",
        "<body>",
        "<h1>bayes_intent demo: the whole package on simulated data</h1>",
        f"<p>{e(summary['description'])}</p>",
        "<ul>"
        + "".join(f"<li>{e(k)}: {v:.1f} s</li>" for k, v in summary["seconds"].items())
        + "</ul>",
        '<p>Files: <a href="results.json">results.json</a> (every figure), '
        + ", ".join(f'<a href="{e(p)}">{e(p)}</a>' for p in summary["models"])
        + " (the saved models).</p>",
    ]
    for st in stages:
        parts.append(f"<h2>{e(st.title)}</h2>")
        parts += [f"<p>{n}</p>" for n in st.notes]  # notes are escaped where they are made
        for caption, head, rows in st.tables:
            parts.append(
                f"<table><caption>{e(caption)}</caption><thead><tr>"
                + "".join(f"<th>{e(h)}</th>" for h in head)
                + "</tr></thead><tbody>"
            )
            parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in r) + "</tr>" for r in rows]
            parts.append("</tbody></table>")
        for caption, png in st.images.items():
            parts.append(
                f'<figure><img alt="{e(caption)}" src="data:image/png;base64,{png}">'
                f"<figcaption>{e(caption)}</figcaption></figure>"
            )
        if st.links:
            parts.append(
                "<p>"
                + " · ".join(
                    f'<a href="{e(href)}">{e(text)}</a>' for text, href in st.links.items()
                )
                + "</p>"
            )
    parts += ["</body>", "</html>", ""]
    return "\n".join(parts)
