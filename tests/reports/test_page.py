"""The demo's index page: what a stage hands over is what the page shows, escaped."""

from __future__ import annotations

import base64
from html.parser import HTMLParser

import matplotlib
import numpy as np

from bayes_intent.reports.page import Stage, label_strip, new_figure, png_base64, render_page


class _Collect(HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict]] = []
        self.text: list[str] = []

    def handle_starttag(self, tag, attrs):
        self.tags.append((tag, dict(attrs)))

    def handle_data(self, data):
        self.text.append(data)


def _summary():
    return {"description": "seed <0>", "seconds": {"fit": 1.25}, "models": ["models/a&b.json"]}


def test_a_stage_becomes_a_section_with_its_table_figure_and_links():
    fig, ax = new_figure(1, 1, size=(2.0, 1.0))
    ax[0, 0].plot([0, 1], [1, 0])
    png = png_base64(fig)
    stage = Stage(
        "Fit <all>",
        images={"a <curve>": png},
        tables=[("cap & tion", ["x", "y<"], [["1", "<b>2</b>"]])],
        notes=["<b>PASS</b>"],
        links={"report": "posterior/report.html"},
    )
    text = render_page([stage], _summary())
    page = _Collect()
    page.feed(text)
    body = "".join(page.text)
    # text from the stage is escaped: it shows as written, it does not become markup
    assert "Fit <all>" in body and "<b>2</b>" in body and "seed <0>" in body
    assert [t for t, _ in page.tags].count("b") == 1  # only the note's, made as HTML
    imgs = [a for t, a in page.tags if t == "img"]
    assert len(imgs) == 1 and imgs[0]["alt"] == "a <curve>"
    data = base64.b64decode(imgs[0]["src"].removeprefix("data:image/png;base64,"))
    assert data.startswith(b"\x89PNG")
    hrefs = [a["href"] for t, a in page.tags if t == "a"]
    assert hrefs == ["results.json", "models/a&b.json", "posterior/report.html"]
    assert "fit: 1.2 s" in body or "fit: 1.3 s" in body


def test_figures_leave_pyplot_alone():
    import matplotlib.pyplot as plt

    backend, figures = matplotlib.get_backend(), plt.get_fignums()
    fig, ax = new_figure(2, 1)
    label_strip(ax[0, 0], ["a", "b", "zz"], 10.0, ["a", "b"])
    png_base64(fig)
    assert ax.shape == (2, 1)
    assert matplotlib.get_backend() == backend and plt.get_fignums() == figures
    # labels outside `names` are masked out of the strip, the others keep their colour index
    codes = ax[0, 0].images[0].get_array()
    assert codes.mask.tolist() == [[False, False, True]]
    assert np.asarray(codes)[0, :2].tolist() == [0, 1]
