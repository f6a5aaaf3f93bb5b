"""The main job end to end at tiny sizes: the index page, results.json and the saved models."""

from __future__ import annotations

import base64
import json
from html.parser import HTMLParser
from pathlib import Path

import pytest

import bayes_intent
from bayes_intent.demo import DemoSizes, run_demo
from tests._browser import BROWSERS, check_page, find_browser

# Small enough for the test suite, large enough for every stage to have data: two users (one
# held out) everywhere, a few reaches per rail, a handful of draws.
TINY = DemoSizes(
    peg_users=2,
    peg_trials=2,
    targeting_users=2,
    teleop_trials=9,
    affordance_people=2,
    affordance_trials=6,
    dp_draws=40,
    draws=40,
    tune=40,
    chains=2,
    stride=10,
)
STAGES = (
    "training",
    "task_language",
    "decomposition",
    "posterior",
    "online_segmentation",
    "activity",
    "teleop_alarm",
    "affordance",
)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    results = run_demo(out, sizes=TINY, quiet=True, progress=False)
    return out, results


class _Page(HTMLParser):
    """Collects images, links and the open/close balance of an HTML page."""

    VOID = {"meta", "img", "br", "hr", "link", "input"}

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []
        self.stack: list[str] = []
        self.errors: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a.get("src", ""))
        if tag == "a":
            self.links.append(a.get("href", ""))
        if tag not in self.VOID:
            self.stack.append(tag)

    def handle_endtag(self, tag):
        if not self.stack or self.stack[-1] != tag:
            self.errors.append(f"</{tag}> closes {self.stack[-1:] or 'nothing'}")
        else:
            self.stack.pop()


def test_index_page_is_valid_and_self_contained(demo):
    out, _ = demo
    text = (out / "index.html").read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    page = _Page()
    page.feed(text)
    page.close()
    assert not page.errors and not page.stack, (page.errors, page.stack)
    assert len(page.images) >= len(STAGES)
    for src in page.images:  # every figure is embedded data that decodes to a PNG
        assert src.startswith("data:image/png;base64,"), src[:40]
        assert base64.b64decode(src.split(",", 1)[1]).startswith(b"\x89PNG")
    assert page.links
    for href in page.links:  # every link points to a file the demo wrote
        assert (out / href).is_file(), href
    assert "posterior/report.html" in page.links
    assert "Convergence verdict" in text and "published" in text


def test_results_json_holds_every_stage(demo):
    out, results = demo
    doc = json.loads((out / "results.json").read_text())
    assert doc == json.loads(json.dumps(results))
    for stage in STAGES:
        assert doc[stage], stage
    assert set(doc["seconds"]) >= {"simulate", "train", "evaluate", "posterior", "affordance"}
    folds = doc["task_language"]["folds"]
    assert len(folds) == TINY.peg_users
    assert all(0 <= f["sample_accuracy"] <= 100 for f in folds)
    pmf = doc["decomposition"]["n_states_pmf"]
    assert abs(sum(pmf) - 1) < 1e-6
    assert doc["posterior"]["sampler"] in ("nutpie", "pymc")
    assert isinstance(doc["posterior"]["passed"], bool)
    alarms = doc["teleop_alarm"]["statistics"]
    assert alarms["n_trials"] == TINY.teleop_trials - 2 * TINY.teleop_trials // 3
    assert 0 <= doc["affordance"]["effect_accuracy_at_end"] <= 1


def test_saved_models_load_back(demo):
    out, results = demo
    from bayes_intent.affordance import AffordanceNetwork
    from bayes_intent.hmm import GaussianHMM
    from bayes_intent.recognize import ActivityRecognizer, TaskRecognizer

    kinds = {
        "task_recognizer": TaskRecognizer,
        "gesture_recognizer": TaskRecognizer,
        "activity_recognizer": ActivityRecognizer,
        "affordance_network": AffordanceNetwork,
        "position_dp_hmm": GaussianHMM,
    }
    assert {Path(m).name.split(".")[0] for m in results["models"]} == set(kinds)
    for rel in results["models"]:
        model = bayes_intent.load(out / rel)
        assert isinstance(model, kinds[Path(rel).name.split(".")[0]])
    task = bayes_intent.load(out / "models" / "task_recognizer.json")
    assert task.insertion_penalty_ == pytest.approx(results["training"]["insertion_penalty"])
    from bayes_intent.reports import load_posterior

    idata = load_posterior(out / "posterior" / "insert.nc")
    assert idata.posterior.sizes["chain"] == TINY.chains


# ---------------------------------------------------------------------- in a real browser
_BROWSER = find_browser()
needs_browser = pytest.mark.skipif(
    _BROWSER is None,
    reason="no Chromium on the PATH (tried " + ", ".join(BROWSERS) + "): install it with the "
    "system's package manager (e.g. apt-get install chromium) to run the browser test",
)


def _assert_renders(found: dict, page: str) -> None:
    assert found["n_images"] > 0, page
    assert not found["broken_images"], (page, found["broken_images"])
    assert all(w > 0 for w in found["image_widths"]), (page, found["image_widths"])
    bad = [href for href, ok in found["links"].items() if ok is False]
    assert not bad, (page, bad)
    assert not found["errors"], (page, found["errors"])
    assert not found["bad_words"], (page, found["bad_words"])


@needs_browser
@pytest.mark.parametrize("page", ["index.html", "posterior/report.html"])
def test_pages_render_in_a_browser(demo, page, tmp_path):
    out, _ = demo
    found = check_page(out / page, tmp_path / "profile", _BROWSER)
    _assert_renders(found, page)
    if page == "index.html":  # the per-part reports the page links to are reachable
        assert found["links"]["posterior/report.html"] is True
        assert sum(ok is True for ok in found["links"].values()) >= 2


@needs_browser
def test_browser_check_sees_what_is_broken(tmp_path):
    """The checks can fail: a page with each fault is reported with each fault."""
    good = base64.b64encode((Path(bayes_intent.__file__).parent / "_io.py").read_bytes())
    (tmp_path / "there.txt").write_text("here\n")
    (tmp_path / "page.html").write_text(
        "<!DOCTYPE html><html><head><title>t</title></head><body>"
        f'<img alt="not a png" src="data:image/png;base64,{good[:40].decode()}">'
        '<img alt="missing file" src="missing.png">'
        '<a href="there.txt">ok</a> <a href="gone.html">gone</a> <a href="#nowhere">x</a>'
        "<p>accuracy NaN %, value undefined</p>"
        "<script>console.error('boom'); undefinedFunction();</script>"
        "</body></html>"
    )
    found = check_page(tmp_path / "page.html", tmp_path / "profile", _BROWSER)
    assert sorted(found["broken_images"]) == ["missing file", "not a png"]
    assert found["links"] == {"there.txt": True, "gone.html": False, "#nowhere": False}
    assert any("boom" in e for e in found["errors"])
    assert any("undefinedFunction" in e for e in found["errors"])
    assert any("missing.png" in e for e in found["errors"])
    assert found["bad_words"] == ["NaN", "undefined"]
    with pytest.raises(AssertionError):
        _assert_renders(found, "page.html")
