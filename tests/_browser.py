"""Open an HTML page in headless Chromium and report what a reader would see broken.

No Python dependency beyond the standard library: a copy of the page, beside the original so
relative links resolve the same way, gets a small script that records console errors and
failed loads from the start, and once the page has loaded writes its checks into the DOM as
JSON; ``chromium --dump-dom`` prints that DOM and `check_page` reads the JSON back.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from pathlib import Path
from typing import Any

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
MARKER = "__browser_check__"
# words that mean a number or a value went missing on its way into the text
BAD_WORDS = ("NaN", "undefined")

_SCRIPT = """<script>
(function () {
  var errors = [];
  var error = console.error;
  console.error = function () {
    errors.push("console.error: " + Array.prototype.join.call(arguments, " "));
    return error.apply(console, arguments);
  };
  window.addEventListener("error", function (e) {
    var t = e.target;
    if (t && t !== window && (t.src || t.href)) {
      errors.push("failed to load " + String(t.src || t.href).slice(0, 120));
    } else {
      errors.push("uncaught: " + e.message);
    }
  }, true);
  window.addEventListener("unhandledrejection", function (e) {
    errors.push("unhandled rejection: " + e.reason);
  });
  function resolves(href) {
    if (href.charAt(0) === "#") {
      return href.length === 1 || document.getElementById(href.slice(1)) !== null;
    }
    if (/^[a-z][a-z0-9+.-]*:/i.test(href) && !/^file:/i.test(href)) {
      return null;  // another site: not this page's business
    }
    var xhr = new XMLHttpRequest();
    try {
      xhr.open("GET", href, false);
      xhr.overrideMimeType("text/plain; charset=x-user-defined");
      xhr.send();
      return (xhr.status === 0 || xhr.status === 200) && xhr.responseText.length > 0;
    } catch (err) {
      return false;
    }
  }
  window.addEventListener("load", function () {
    var images = Array.prototype.slice.call(document.images);
    var broken = images.filter(function (im) { return !(im.complete && im.naturalWidth > 0); });
    var hrefs = Array.prototype.map.call(
      document.querySelectorAll("a[href]"), function (a) { return a.getAttribute("href"); });
    var links = {};
    hrefs.forEach(function (h) { links[h] = resolves(h); });
    var text = document.body ? document.body.innerText : "";
    var words = %(words)s.filter(function (w) {
      return new RegExp("\\\\b" + w + "\\\\b").test(text);
    });
    var out = document.createElement("pre");
    out.id = "%(marker)s";
    out.textContent = JSON.stringify({
      n_images: images.length,
      broken_images: broken.map(function (im) { return im.alt || im.src.slice(0, 60); }),
      image_widths: images.map(function (im) { return im.naturalWidth; }),
      links: links,
      errors: errors,
      bad_words: words,
      title: document.title,
      text_length: text.length
    });
    document.body.appendChild(out);
  });
})();
</script>"""


def find_browser() -> str | None:
    """The first Chromium-like browser on the PATH, or None."""
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    return None


def _instrument(page: Path) -> Path:
    text = page.read_text(encoding="utf-8")
    script = _SCRIPT % {"words": json.dumps(list(BAD_WORDS)), "marker": MARKER}
    head = re.search(r"<head[^>]*>", text, re.I)
    at = head.end() if head else 0
    copy = page.with_name(f".{page.stem}.browser-check.html")
    copy.write_text(text[:at] + script + text[at:], encoding="utf-8")
    return copy


def check_page(page: Path, profile: Path, browser: str, timeout: float = 120.0) -> dict[str, Any]:
    """Load ``page`` in headless ``browser`` and return the injected script's findings.

    Parameters
    ----------
    page : Path
        The HTML file (its relative links and images resolve from its folder).
    profile : Path
        A fresh, empty folder for the browser's profile.
    browser : str
        Path of the Chromium executable.
    timeout : float
        Seconds before the browser is given up.

    Returns
    -------
    dict
        ``n_images``, ``broken_images`` (alt text), ``image_widths``, ``links`` (href to
        True/False, or None for other sites), ``errors`` (console errors and failed loads),
        ``bad_words`` (any of `BAD_WORDS` in the rendered text), ``title``, ``text_length``
        and ``stderr`` (the browser's own log, for messages).
    """
    copy = _instrument(page)
    try:
        argv = [
            browser,
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--allow-file-access-from-files",  # the link checks read sibling files
            f"--user-data-dir={profile}",
            "--virtual-time-budget=10000",
            "--dump-dom",
            copy.resolve().as_uri(),
        ]
        env = {**os.environ, "HOME": str(profile)}
        done = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env)
    finally:
        copy.unlink(missing_ok=True)
    found = re.search(rf'<pre id="{MARKER}">(.*?)</pre>', done.stdout, re.S)
    if found is None:
        raise AssertionError(
            f"the page's checks never ran (exit {done.returncode}); browser said:\n"
            + done.stderr[-2000:]
        )
    import html

    result: dict[str, Any] = json.loads(html.unescape(found.group(1)))
    result["stderr"] = done.stderr
    return result
