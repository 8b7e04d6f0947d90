"""Test-session settings and the headless-Chromium fixture.

One BLAS/OpenMP thread per process: the suite's arrays are small, and on a 2-core machine
OpenBLAS's default threading makes small products and identifications several times
slower when another process competes (measured: one PBSID identification 3 s instead of
0.25 s). Set before numpy is imported by any test module.

The results stores' signing key is a throw-away file per test session.
"""

import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
# Stores sign their rows with a key outside the store (vibrogym.evaluation.provenance): the
# tests' key lives in a temporary folder, never in the user's ~/.config.
os.environ["VIBROGYM_SIGNING_KEY"] = str(
    Path(tempfile.mkdtemp(prefix="vibrogym-key-")) / "signing.key"
)


@pytest.fixture()
def chromium_dom(tmp_path):
    """``render(path) -> DOM``: the page as headless Chromium parsed it (Debian's
    ``chromium``; skipped where it is not installed; .ci/run installs it)."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("Debian's chromium is not installed (.ci/run installs it)")

    def render(page):
        out = subprocess.run(
            [
                browser,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-background-networking",
                "--disable-component-update",
                "--no-first-run",
                f"--user-data-dir={tmp_path / 'profile'}",
                "--virtual-time-budget=3000",
                "--run-all-compositor-stages-before-draw",
                "--dump-dom",
                page.as_uri(),
            ],
            capture_output=True,
            text=True,
            timeout=60,
        )
        return out.stdout

    return render
