"""Take the screenshots of docs/report.md from a report page (see the commands there).

Run: ``python docs/report/screenshots.py mviper.html docs/report`` (needs Playwright and
Chromium, as the browser tests do).
"""

import shutil
import sys
from pathlib import Path

from playwright.sync_api import sync_playwright

FRAME = "() => new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))"


def main(page_path: str, outdir: str) -> None:
    out = Path(outdir)
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu"])
        page = browser.new_page(viewport={"width": 1240, "height": 900})
        page.goto(Path(page_path).resolve().as_uri())
        page.add_style_tag(content="#filters{position:static}")  # it would cover the shots
        page.screenshot(path=out / "report-top.png")
        shots = {
            "report-violation.png": ('.spec[data-spec="1"] .viol[data-leaf="194"]', True),
            "report-replay.png": ('.spec[data-spec="3"] .viol[data-leaf="150"]', False),
            "report-eval.png": ("#eval0", False),
        }
        for name, (selector, details) in shots.items():
            el = page.locator(selector).first
            el.scroll_into_view_if_needed()
            if details:
                el.evaluate("e => e.querySelectorAll('details').forEach(d => d.open = true)")
            page.evaluate(FRAME)
            el.screenshot(path=out / name)
        browser.close()


if __name__ == "__main__":
    main(*sys.argv[1:3])
