"""report.html renders in headless Chromium with every embedded figure decoded (img.complete && naturalWidth > 0,
counted by the page's own script and read back through --dump-dom), and a damaged figure is detected."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

pytestmark = pytest.mark.browser

CHROMIUM = next((p for p in (shutil.which(n) for n in ("chromium", "chromium-browser", "google-chrome")) if p), None)
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--virtual-time-budget=20000"]

if CHROMIUM is None:  # pragma: no cover - depends on the machine
    pytest.skip("headless Chromium not installed (Debian: apt-get install -y chromium; .ci/run installs it)",
                allow_module_level=True)


def chromium(url: str, profile: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *extra, url], capture_output=True,
                          text=True, timeout=180, check=False)


@pytest.fixture(scope="module")
def report(quick_reproduction) -> Path:
    """The quick reproduction's report (made once per session, conftest.py; read-only here)."""
    assert quick_reproduction.returncode == 0, quick_reproduction.stderr[-2000:]
    assert len(list((quick_reproduction.out / "figures").glob("*.png"))) == 30
    return quick_reproduction.out / "report.html"


def figure_check(dom: str) -> tuple[int, int]:
    m = re.search(r'id="figure-check"[^>]*data-loaded="(\d+)"[^>]*data-total="(\d+)"', dom)
    assert m, "the page's figure check did not run"
    return int(m.group(1)), int(m.group(2))


def test_the_report_renders_with_every_figure_loaded(report, tmp_path):
    p = chromium(report.as_uri(), tmp_path / "profile", "--dump-dom")
    assert p.returncode == 0, p.stderr[-2000:]
    dom = p.stdout
    loaded, total = figure_check(dom)
    # 30 figures + the MBFT and NNFT stroboscopes + the robustness section's initial-error sweep
    assert total == 33 == len(re.findall(r"<img ", dom))
    assert len(re.findall(r'<video [^>]*src="data:video/mp4;base64,', dom)) == 2  # their clips (report/motion.py)
    assert loaded == total
    # the claims table rendered with a computed verdict in every cell
    check_claims_table(dom)
    assert "Claims of the paper" in dom


def claims_verdicts(page: str) -> list[str]:
    """The verdict texts inside the claims table only (the runs and metrics tables use the same badge class)."""
    m = re.search(r'<table class="claims">(.*?)</table>', page, flags=re.S)
    assert m, "no claims table"
    return re.findall(r'<span class="verdict [a-z]+">([^<]*)</span>', m.group(1))


def check_claims_table(page: str) -> None:
    """One verdict per claim for the paper's gains, and one per NNFT claim for the strong gains, each a verdict."""
    from spacerobot.report.claims import CLAIMS, VERDICTS

    found = claims_verdicts(page)
    assert len(found) == len(CLAIMS) + sum(c.uses_nnft for c in CLAIMS), found
    assert set(found) <= set(VERDICTS), found


def test_an_empty_claims_table_fails_the_check(report):
    """Negative control: the same page with the claims table's rows removed (the runs and metrics tables still
    hold their status badges, which the old count accepted) fails."""
    html = report.read_text()
    check_claims_table(html)  # the page as written passes
    start = html.index('<table class="claims">')
    body = html.index("<tbody>", start) + len("<tbody>")
    emptied = html[:body] + html[html.index("</tbody>", body):]
    assert claims_verdicts(emptied) == []
    assert emptied.count('class="verdict ') >= 11 + 10  # what the old test counted: still satisfied
    with pytest.raises(AssertionError):
        check_claims_table(emptied)


def test_a_damaged_figure_is_detected_by_the_same_check(report, tmp_path):
    html = report.read_text()
    start = html.index('src="data:image/png;base64,') + len('src="data:image/png;base64,')
    broken = html[:start] + "AAAA" + html[start + 400:]  # corrupt the first PNG's header
    bad = tmp_path / "broken.html"
    bad.write_text(broken)
    p = chromium(bad.as_uri(), tmp_path / "profile", "--dump-dom")
    assert p.returncode == 0, p.stderr[-2000:]
    loaded, total = figure_check(p.stdout)
    assert (loaded, total) == (32, 33)  # 30 figures + 2 stroboscopes (report/motion.py) + the sweep, one broken


def test_the_report_screenshot_is_a_non_blank_page(report, tmp_path):
    shot = tmp_path / "shot.png"
    p = chromium(report.as_uri(), tmp_path / "profile", f"--screenshot={shot}", "--window-size=1400,1800")
    assert p.returncode == 0, p.stderr[-2000:]
    import matplotlib.image as mpimg

    img = mpimg.imread(shot)
    assert img.shape[0] >= 1000 and img.shape[1] >= 1000
    assert img[..., :3].std() > 0.05  # text, tables and colour: far from a blank page
