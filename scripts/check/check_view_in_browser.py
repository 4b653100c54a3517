"""What a person sees of a `pixelds view` page in a real browser (Debian's chromium, headless).

Writes the page, has chromium load it twice: once to report, from inside the page, how many of its
pictures decoded (naturalWidth > 0) and the agreement line, once for a screenshot. Then measures the
screenshot (distinct colours, share of non-background pixels), prints the figures and exits 1 when
a picture did not decode or the screenshot is blank.

    apt-get install chromium    # once
    .venv/bin/python scripts/check/check_view_in_browser.py outputs/datasets/finetune_house_building_4 \
        --episode 0 --policy results/demos/house_building_4/demos_50/seed-0 \
        --png docs/view_house_building_4.png
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

PROBE = """<script>
window.addEventListener("load", () => {
  const imgs = [...document.images];
  const ok = imgs.filter((i) => i.complete && i.naturalWidth > 0).length;
  const out = document.createElement("pre");
  out.id = "pixelds-probe";
  out.textContent = `images ${ok} of ${imgs.length} decoded`;
  document.body.appendChild(out);
});
</script>"""


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return name
    sys.exit("no chromium found: apt-get install chromium")


def run_browser(args: list[str]) -> str:
    base = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars"]
    done = subprocess.run(base + args, capture_output=True, text=True, timeout=120, check=True)
    return done.stdout


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("dataset")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--policy", default=None, help="run folder or Hub id (optional)")
    p.add_argument("--png", required=True, help="where to write the screenshot")
    p.add_argument("--width", type=int, default=1100)
    p.add_argument("--height", type=int, default=1500)
    a = p.parse_args()

    from pixelds.viz.view import episode_page

    policy = None
    if a.policy:
        from pixelds.policies.loading import load_policy

        policy = load_policy(a.policy)
    page = episode_page(a.dataset, a.episode, policy)
    with tempfile.TemporaryDirectory() as tmp:
        shown, probed = Path(tmp) / "view.html", Path(tmp) / "probe.html"
        shown.write_text(page)
        probed.write_text(page.replace("</body>", PROBE + "</body>"))
        dom = run_browser(["--virtual-time-budget=5000", "--dump-dom", probed.as_uri()])
        size = f"--window-size={a.width},{a.height}"
        run_browser([f"--screenshot={Path(a.png).resolve()}", size, shown.as_uri()])

    probe = re.search(r"images (\d+) of (\d+) decoded", dom)
    agreement = re.search(r"greedy action = the expert's in (\d+) of (\d+) states", dom)
    img = np.asarray(Image.open(a.png).convert("RGB"))
    found, counts = np.unique(img.reshape(-1, 3), axis=0, return_counts=True)
    background = np.all(img == found[counts.argmax()], axis=2)  # the page's own colour
    colours = len(found)
    print(f"page: {len(page) / 1024:.0f} KiB; screenshot {a.png}: {img.shape[1]} x {img.shape[0]} px")
    print(f"in chromium: {probe.group(0) if probe else 'no probe output'}")
    if agreement:
        print(f"agreement shown: {agreement.group(0)}")
    share = 100 * (1 - background.mean())
    print(f"screenshot: {colours} distinct colours, {share:.1f}% non-background pixels")
    ok = bool(probe) and probe.group(1) == probe.group(2) and int(probe.group(2)) > 0
    ok = ok and colours > 100 and background.mean() < 0.95
    print("OK" if ok else "FAILED: a picture did not decode or the screenshot is blank")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
