"""Screenshots of every page of the documentation site, for a person to look at (issue 44): figures render,
tables fit, nothing overflows.

    python bench/screenshots.py [--out results/screenshots]

Builds the site (mkdocs build --strict) into a temporary directory and opens each page in headless Chromium
(Debian's `chromium` package), one PNG per page.  Where no Chromium is installed it says so and exits 0:
the screenshots are for review, never a test CI has to pass.
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BROWSERS = ("chromium", "chromium-browser", "google-chrome")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "screenshots")
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=2400)
    args = ap.parse_args(argv)
    browser = next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)
    if browser is None:
        print(f"no headless browser ({', '.join(BROWSERS)}) on this machine: no screenshots taken "
              "(apt install chromium, then run this again)")
        return 0
    with tempfile.TemporaryDirectory() as site:
        subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", site], cwd=ROOT, check=True)
        args.out.mkdir(parents=True, exist_ok=True)
        for page in sorted(Path(site).rglob("index.html")):
            rel = page.parent.relative_to(site)
            name = "home" if rel == Path(".") else rel.as_posix().replace("/", "_")  # the root is ".", not ""
            shot = args.out / f"{name}.png"
            subprocess.run([browser, "--headless", "--disable-gpu", "--no-sandbox", "--hide-scrollbars",
                            f"--window-size={args.width},{args.height}", f"--screenshot={shot}", page.as_uri()],
                           check=True, capture_output=True, timeout=120)
            print(f"written {shot}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
