"""The report as a PDF a reviewer prints: index.html through headless Chromium, driven by Playwright.

The page's print stylesheet (`pneutune.report.html`) lays it out on A4: each study from a new page,
figures and tables never split, no link chrome.  Before printing, the folded tables are opened and each
figure's screen PNG is swapped for its 200 dpi print copy (``print/<name>``, when it exists), so the
PDF's figures are sharp on paper.  Chromium is the system's (Debian's ``/usr/bin/chromium``, found on
PATH or given), launched by its path: Playwright downloads no browser.

``make report-pdf`` (or ``python -m pneutune.report.pdf report/index.html``) writes report/report.pdf.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

#: Names of a Chromium executable, tried on PATH in this order.
CHROMIUM_NAMES = ("chromium", "chromium-browser", "google-chrome")
#: Time allowed for the page and its print copies to load, and for the PDF to be written (ms).
TIMEOUT_MS = 120_000

_PREPARE = """async () => {
  document.querySelectorAll('details').forEach((d) => { d.open = true; });
  const imgs = [...document.images];
  imgs.forEach((i) => { if (i.dataset.print) i.src = i.dataset.print; });
  await Promise.all(imgs.map((i) => i.complete && i.naturalWidth ? null
    : new Promise((ok) => { i.onload = ok; i.onerror = ok; })));
  return imgs.map((i) => i.naturalWidth);
}"""

_FOOTER = (
    "<div style='font-size:8px;width:100%;text-align:center;color:#555'>pneutune reproduction · "
    "<span class='pageNumber'></span> / <span class='totalPages'></span></div>"
)


def chromium_path() -> str | None:
    """The first Chromium of `CHROMIUM_NAMES` on PATH, or None."""
    return next((p for p in map(shutil.which, CHROMIUM_NAMES) if p), None)


def write_pdf(index: Path, pdf: Path | None = None, *, chromium: str | None = None) -> Path:
    """Print the report `index` (its index.html) to `pdf` (default: report.pdf beside it); return the path.

    ValueError for a missing page, RuntimeError when Playwright or Chromium is not there or an image
    of the page does not load."""
    index = Path(index)
    if index.is_dir():
        index = index / "index.html"
    if not index.is_file():
        raise ValueError(f"report {index}: no such page (make one with `pneutune reproduce --out DIR`)")
    pdf = Path(pdf) if pdf is not None else index.with_name("report.pdf")
    exe = chromium or chromium_path()
    if exe is None:
        raise RuntimeError(f"no Chromium on PATH (tried {', '.join(CHROMIUM_NAMES)}): apt-get install chromium")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise RuntimeError(
            "the PDF needs Playwright: pip install 'pneutune[test]' (or pip install playwright)"
        ) from None
    from playwright.sync_api import Error as PlaywrightError

    try:
        _print(sync_playwright, exe, index, pdf)
    except PlaywrightError as exc:  # the browser's own failure, in one line
        raise RuntimeError(f"Chromium ({exe}) could not print {index}: {str(exc).splitlines()[0]}") from None
    return pdf


def _print(sync_playwright, exe: str, index: Path, pdf: Path) -> None:
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=exe, args=["--no-sandbox", "--disable-gpu"])
        try:
            page = browser.new_page()
            page.set_default_timeout(TIMEOUT_MS)
            page.goto(index.resolve().as_uri(), wait_until="load")
            widths = page.evaluate(_PREPARE)
            if any(not w for w in widths):
                raise RuntimeError(f"report {index}: {sum(not w for w in widths)} image(s) did not load")
            page.emulate_media(media="print")
            page.pdf(
                path=str(pdf),
                format="A4",
                print_background=True,
                prefer_css_page_size=True,
                display_header_footer=True,
                header_template="<div></div>",
                footer_template=_FOOTER,
            )
        finally:
            browser.close()


def main(argv: list[str] | None = None) -> int:
    """``python -m pneutune.report.pdf [INDEX] [--out PDF]``: exit 0, or one line on stderr and exit 2."""
    ap = argparse.ArgumentParser(prog="python -m pneutune.report.pdf", description=__doc__.splitlines()[0])
    ap.add_argument("index", nargs="?", default="report/index.html", help="the report's index.html (or its folder)")
    ap.add_argument("--out", default=None, help="the PDF (default: report.pdf beside index.html)")
    ap.add_argument("--chromium", default=None, help="a Chromium executable (default: found on PATH)")
    args = ap.parse_args(argv)
    try:
        path = write_pdf(Path(args.index), None if args.out is None else Path(args.out), chromium=args.chromium)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"pneutune: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
