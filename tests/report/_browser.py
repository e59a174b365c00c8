"""Render a report in headless Chromium: which images loaded, and a screenshot."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--hide-scrollbars"]

# run on the load event (every <img> has loaded or failed by then): record per image
# whether it decoded (naturalWidth > 0) on <body> for --dump-dom to show
PROBE = """<script>
window.addEventListener("load", () => {
  const imgs = [...document.images];
  const bad = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src.slice(-80));
  document.body.dataset.imagesTotal = imgs.length;
  document.body.dataset.imagesLoaded = imgs.length - bad.length;
  document.body.dataset.imagesFailed = bad.join(" | ");
});
</script>"""


def chromium() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path
    return None


def _run(exe: str, args: list[str], profile: Path, timeout: float = 90) -> str:
    cmd = [exe, *FLAGS, f"--user-data-dir={profile}", *args]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    return out.stdout


def image_status(html: Path, profile: Path) -> dict[str, object]:
    """{total, loaded, failed, dom} for the page (a probe copy beside it, so relative
    figure paths resolve the same way)."""
    exe = chromium()
    assert exe, "chromium is not installed"
    probe = html.with_name(f".probe-{html.name}")
    probe.write_text(html.read_text(encoding="utf-8").replace("</body>", PROBE + "</body>"),
                     encoding="utf-8")
    try:
        dom = _run(exe, ["--dump-dom", probe.resolve().as_uri()], profile)
    finally:
        probe.unlink(missing_ok=True)
    body = re.search(r"<body([^>]*)>", dom)
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body.group(1))) if body else {}
    return {"total": int(attrs.get("images-total", -1)),
            "loaded": int(attrs.get("images-loaded", -1)),
            "failed": attrs.get("images-failed", ""), "dom": dom}


def screenshot(html: Path, png: Path, profile: Path, size: tuple[int, int] = (1200, 3000)
               ) -> Path:
    exe = chromium()
    assert exe, "chromium is not installed"
    _run(exe, [f"--screenshot={png}", f"--window-size={size[0]},{size[1]}",
               "--virtual-time-budget=5000", html.resolve().as_uri()], profile)
    return png
