"""Screenshots of the design tool and the viewer for the README (docs/images/).

Opens the bundled mug in ``handhold design`` (the handle selected, its region's grasp
previewed for a p50-male hand), the wheel in ``handhold design`` (its ``wheel`` node
selected with the gizmo on its pivot, the ``Turn`` animation open for editing, the
slots below) and the wheel in ``handhold view`` (its ``Turn`` paused half-way), in
Debian's chromium driven by Playwright, and saves ``docs/images/design-mug.png``,
``docs/images/design-wheel-edit.png`` and ``docs/images/viewer-wheel.png``.

Run: ``.venv/bin/python examples/web_screenshots.py``
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
IMAGES = REPO / "docs" / "images"
CHROMIUM_ARGS = ["--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox"]


def main() -> int:
    from handhold.server import Session, running
    from playwright.sync_api import sync_playwright

    chromium = shutil.which("chromium")
    if chromium is None:
        print("chromium not found: apt-get install chromium", file=sys.stderr)
        return 1
    work = Path(tempfile.mkdtemp(prefix="handhold-shots-"))
    for example in ("mug", "wheel"):
        for f in (REPO / "examples" / example).iterdir():
            shutil.copy(f, work / f.name)
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium, args=CHROMIUM_ARGS)
        page = browser.new_page(viewport={"width": 1360, "height": 820})
        with running(Session.for_design(work / "mug.xml")) as url:
            page.goto(url)
            page.wait_for_selector("body[data-ready='1']", timeout=60_000)
            page.wait_for_selector("#preview-verdict", timeout=60_000)
            # Hover the handle so the tooltip shows what the page knows about it.
            at = page.evaluate("window.handhold.screenOf(0, 3)")
            page.mouse.move(at["x"], at["y"])
            page.wait_for_timeout(300)
            page.screenshot(path=str(IMAGES / "design-mug.png"))
        with running(Session.for_design(work / "wheel.xml")) as url:
            page.goto(url)
            page.wait_for_selector("body[data-ready='1']", timeout=60_000)
            page.click("[data-node='wheel']")
            page.click("[data-edit-animation='Turn']")
            page.click("[data-slot='operator']")
            page.evaluate(
                "(() => { const p = document.getElementById('panel'); const h = [...p."
                "querySelectorAll('h2')].find(x => x.textContent.startsWith('Moving')); "
                "p.scrollTop = h.parentElement.offsetTop - p.offsetTop; })()"
            )
            page.wait_for_timeout(300)
            page.screenshot(path=str(IMAGES / "design-wheel-edit.png"))
        with running(Session.for_view(work / "wheel.xml")) as url:
            page.goto(url)
            page.wait_for_selector("body[data-ready='1']", timeout=60_000)
            page.evaluate("window.handhold.seek(window.handhold.duration / 2)")
            page.wait_for_timeout(300)
            page.screenshot(path=str(IMAGES / "viewer-wheel.png"))
        browser.close()
    shutil.rmtree(work, ignore_errors=True)
    print(f"wrote design-mug.png, design-wheel-edit.png and viewer-wheel.png in {IMAGES}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
