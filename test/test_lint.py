"""Static checks of the code base (pyflakes and pycodestyle rules through ruff)."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
RUFF = shutil.which("ruff", path=str(Path(sys.executable).parent)) or shutil.which("ruff")


@pytest.mark.skipif(RUFF is None, reason="ruff is not installed")
def test_ruff_finds_nothing():
    r = subprocess.run([RUFF, "check", "--select", "E,F,W", "--line-length", "110",
                        "--output-format", "concise", "parachute_sim", "bench", "tools", "test"],
                       cwd=REPO, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
