"""The Taichi batch on a GPU gives the CPU's results to f64 round-off.

Runs where a CUDA or Vulkan device answers; elsewhere it is reported as skipped (the CPU
backend carries every other test). The two runs are separate processes, since Taichi holds
one backend per process (:mod:`tbi_taichi.solver.backend`).
"""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

CASE = Path(__file__).resolve().parent / "gpu_case.py"


def _has_gpu() -> bool:
    if shutil.which("nvidia-smi") is None and shutil.which("vulkaninfo") is None:
        return False
    probe = "from tbi_taichi.solver.backend import init; print(init('gpu').arch)"
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=300)
    return done.returncode == 0


@pytest.mark.gpu
def test_gpu_equals_cpu_to_round_off(tmp_path):
    if not _has_gpu():
        pytest.skip("no CUDA or Vulkan device: the GPU comparison runs where one is")
    out = {}
    for arch in ("gpu", "cpu"):
        path = tmp_path / f"{arch}.npz"
        subprocess.run([sys.executable, str(CASE), arch, str(path)], check=True, timeout=900)
        out[arch] = np.load(path)
    gpu, cpu = out["gpu"], out["cpu"]
    assert str(gpu["arch"]) not in ("x64", "arm64")
    np.testing.assert_array_equal(gpu["iterations"], cpu["iterations"])
    for name in ("deck_peak", "carbody_acc_max", "wheel_force_max", "unloading_max", "derailment_max",
                 "wheelset_lateral_max", "deck_acc", "wheel_force", "carbody_acc"):
        scale = np.abs(cpu[name]).max()
        np.testing.assert_allclose(gpu[name], cpu[name], rtol=0, atol=1e-9 * scale, err_msg=name)
