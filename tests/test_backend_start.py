"""Taichi's start-up lines stay out of an API user's way (issue 14)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest


@pytest.mark.parametrize("debug", [False, True])
def test_the_api_starts_taichi_without_its_start_line_unless_debugging(debug):
    """``tbi_taichi.solver.backend.init`` (what ``tbi_taichi.run`` calls) prints nothing of
    Taichi's start-up on stdout or stderr; with TBI_TAICHI_DEBUG the "Starting on arch" line
    goes to stderr."""
    env = {k: v for k, v in os.environ.items() if k not in ("TI_LOG_LEVEL", "TBI_TAICHI_DEBUG")}
    if debug:
        env["TBI_TAICHI_DEBUG"] = "1"
    code = "from tbi_taichi.solver.backend import init; init('cpu')"
    done = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "Starting on arch" not in done.stdout
    assert ("[Taichi] Starting on arch" in done.stderr) == debug, done.stderr

