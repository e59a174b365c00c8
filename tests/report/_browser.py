"""Render a report in headless Chromium: which images loaded and where they were laid
out, and a screenshot to check that they were painted."""

from __future__ import annotations

import html as _html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars", "--force-device-scale-factor=1"]
WINDOW = (1200, 6000)  # the same for the probe and the screenshot: the same layout

# run on the load event (every <img> has loaded or failed by then): record per image
# whether it decoded (naturalWidth > 0) and where it was laid out, on <body> for
# --dump-dom to show
PROBE = """<script>
window.addEventListener("load", () => {
  const imgs = [...document.images];
  const info = imgs.map(i => {
    const r = i.getBoundingClientRect();
    const st = getComputedStyle(i);
    return {src: i.getAttribute("src").slice(-80), loaded: i.complete && i.naturalWidth > 0,
            shown: r.width > 50 && r.height > 50 && st.visibility !== "hidden" &&
                   st.display !== "none" && parseFloat(st.opacity) > 0.5,
            x: r.left + window.scrollX, y: r.top + window.scrollY, w: r.width, h: r.height};
  });
  document.body.dataset.imagesTotal = imgs.length;
  document.body.dataset.imagesLoaded = info.filter(i => i.loaded).length;
  document.body.dataset.imagesShown = info.filter(i => i.loaded && i.shown).length;
  document.body.dataset.imagesFailed = info.filter(i => !(i.loaded && i.shown))
    .map(i => i.src).join(" | ");
  document.body.dataset.images = JSON.stringify(info);
});
</script>"""


# a "contact sheet" of the page: everything but the figures hidden, the figures small and
# side by side, so that one screenshot shows every figure as Chromium paints it
SHEET_CSS = """<style>
nav.toc, header.title, footer, .table-wrap, div.tcap, p, pre, h2, h3, h4, figcaption,
ul, .grid2 > :not(figure) { display: none !important; }
main { max-width: none !important; padding: 4px !important; }
section, .grid2 { display: contents !important; }
figure { display: inline-block !important; margin: 3px !important; vertical-align: top; }
figure img { width: 285px !important; height: auto !important; }
</style>"""


def chromium() -> str | None:
    """The browser: $PLUGDEM_CHROMIUM, /usr/bin/chromium, else one on PATH."""
    for cand in (os.environ.get("PLUGDEM_CHROMIUM"), "/usr/bin/chromium"):
        if cand and os.access(cand, os.X_OK):
            return cand
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(exe: str, args: list[str], profile: Path, timeout: float = 120) -> str:
    cmd = [exe, *FLAGS, f"--user-data-dir={profile}", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    return out.stdout


def image_status(html: Path, profile: Path, *, sheet: bool = False) -> dict[str, object]:
    """{total, loaded, shown, failed, images, dom} for the page (a probe copy beside it, so
    relative figure paths resolve the same way). ``images``: per <img> its source tail,
    whether it decoded, whether it was laid out visibly, and its box in page pixels.
    ``sheet``: the contact-sheet layout (:data:`SHEET_CSS`)."""
    exe = chromium()
    assert exe, "chromium is not installed"
    probe = html.with_name(f".probe-{html.name}")
    text = html.read_text(encoding="utf-8")
    if sheet:
        text = text.replace("</head>", SHEET_CSS + "</head>")
    probe.write_text(text.replace("</body>", PROBE + "</body>"), encoding="utf-8")
    try:
        dom = _run(exe, [f"--window-size={WINDOW[0]},{WINDOW[1]}", "--dump-dom",
                         probe.resolve().as_uri()], profile)
    finally:
        probe.unlink(missing_ok=True)
    body = re.search(r"<body([^>]*)>", dom)
    attrs = {k: _html.unescape(v) for k, v in
             re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1))} if body else {}
    return {"total": int(attrs.get("images-total", -1)),
            "loaded": int(attrs.get("images-loaded", -1)),
            "shown": int(attrs.get("images-shown", -1)),
            "failed": attrs.get("images-failed", ""),
            "images": json.loads(attrs.get("images", "[]")), "dom": dom}


def screenshot(html: Path, png: Path, profile: Path, size: tuple[int, int] = WINDOW) -> Path:
    exe = chromium()
    assert exe, "chromium is not installed"
    _run(exe, [f"--screenshot={png}", f"--window-size={size[0]},{size[1]}",
               "--virtual-time-budget=5000", html.resolve().as_uri()], profile)
    return png


def sheet_screenshot(html: Path, png: Path, profile: Path) -> Path:
    """A screenshot of the contact-sheet layout of the page (same window as the probe)."""
    copy = html.with_name(f".sheet-{html.name}")
    copy.write_text(html.read_text(encoding="utf-8").replace("</head>", SHEET_CSS + "</head>"),
                    encoding="utf-8")
    try:
        return screenshot(copy, png, profile)
    finally:
        copy.unlink(missing_ok=True)


def painted(img, box: dict, margin: int = 3) -> tuple[float, float]:
    """(grey-level spread, share of inked pixels: darker than light grey) inside a
    figure's box of a screenshot (an RGB float array). A blank or white image gives 0, 0;
    every chart of the report gives more than 0.05 and 1 %."""
    y0, y1 = int(box["y"]) + margin, int(box["y"] + box["h"]) - margin
    x0, x1 = int(box["x"]) + margin, int(box["x"] + box["w"]) - margin
    crop = img[y0:y1, x0:x1]
    return float(crop.std()), float((crop.mean(axis=2) < 0.75).mean())
