"""The one owner of ``ti.init``: backend choice, precision, fallback.

Taichi facts this module works around (architecture.md): ``ti.init(arch=ti.gpu)`` can crash a
process on a machine with no GPU while it probes OpenGL, so GPUs are asked for by an explicit
list (CUDA, then Vulkan) and the CPU fallback is ours; one runtime per process, and a second
``ti.init`` wipes every field, so initialisation is idempotent and only repeated when the
precision or the backend really changes. Taichi's AST transformer formats a source excerpt
of every node it visits (for its error messages) through ``textwrap``: on the case study 0.85
s of a process's first solve, every run; the excerpts are kept, each line unwrapped
(:func:`_unwrapped_source_excerpts`).
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
from dataclasses import dataclass

_state: dict = {}


class BackendError(RuntimeError):
    """A requested backend cannot be had (e.g. ``gpu`` on a machine without one)."""


@dataclass(frozen=True)
class Backend:
    name: str  # "taichi" or "numpy"
    arch: str  # "x64", "cuda", "vulkan", ... or "numpy"
    precision: str  # "f64" | "f32"
    note: str  # what happened, e.g. "no GPU found: CPU fallback"

    @property
    def is_gpu(self) -> bool:
        return self.arch in ("cuda", "vulkan", "metal", "opengl", "gles", "dx11", "amdgpu")

    def describe(self) -> str:
        base = f"{self.name}:{self.arch} ({self.precision})"
        return f"{base}; {self.note}" if self.note else base


def _ti():
    # Taichi prints its banner and "Starting on arch=..." on stdout, which must stay clean for
    # `tbi-check --json`; the banner is off unless the user asked for it, the rest goes to stderr
    os.environ.setdefault("ENABLE_TAICHI_HEADER_PRINT", "False")
    import taichi as ti

    _unwrapped_source_excerpts()
    return ti


class _Unwrapped:
    """textwrap.TextWrapper's ``wrap`` without the wrapping: a line as it is (none if blank)."""

    def __init__(self, width: int = 80):
        self.width = width

    def wrap(self, text: str) -> list[str]:
        return [text] if text.strip() else []


def _unwrapped_source_excerpts() -> None:
    # Taichi 1.7 builds the excerpt (source line and a caret line under the node) of every AST
    # node it compiles, not only of one that fails, and wraps both at 80 columns with
    # textwrap: 78 k wraps on the case study. The same excerpt unwrapped costs next to
    # nothing and says the same; where the module differs (another Taichi), nothing is changed
    try:
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:
        return
    if getattr(utils, "TextWrapper", None) is not None:
        utils.TextWrapper = _Unwrapped


def _ti_init(ti, **kwargs) -> None:
    # ti.init prints "[Taichi] Starting on arch=..." on stdout: a user of the API (and stdout,
    # which `tbi-check --json` keeps for the JSON) is spared it unless debugging, when it goes
    # to stderr; the Backend returned says what was obtained
    from ..native_log import DEBUG_ENV

    target = sys.stderr if os.environ.get(DEBUG_ENV) else io.StringIO()
    with contextlib.redirect_stdout(target):
        ti.init(**kwargs)


def init(backend: str = "auto", precision: str = "f64", cpu_threads: int | None = None) -> Backend:
    """Initialise Taichi once for this process and say what was obtained.

    ``backend``: "auto" (CUDA, then Vulkan, then CPU), "gpu" (CUDA or Vulkan, else BackendError),
    "cpu", or "numpy" (no Taichi at all). ``cpu_threads``: threads of the CPU backend (default
    every core; a worker process of a local cluster takes its share); read at the first
    initialisation of a backend and precision only.
    """
    if backend == "numpy":
        return Backend("numpy", "numpy", precision, "")
    if precision not in ("f64", "f32"):
        raise ValueError(f"precision must be 'f64' or 'f32', got {precision!r}")
    key = (backend, precision)
    if _state.get("key") == key:
        return _state["backend"]
    ti = _ti()
    fp = ti.f64 if precision == "f64" else ti.f32
    # unrolling_limit=0: the vehicle pass unrolls the car's operator blocks on purpose
    # (packing.row_pattern), past Taichi's 32-iteration warning, which would reach users
    common = dict(default_fp=fp, default_ip=ti.i32, offline_cache=True, log_level=ti.WARN, unrolling_limit=0)
    note = ""
    arch_name = None
    if backend in ("auto", "gpu"):
        try:
            _ti_init(ti, arch=[ti.cuda, ti.vulkan], **common)
            arch_name = ti.lang.impl.current_cfg().arch.name
        except Exception as exc:  # noqa: BLE001 - any failure to get a GPU means fall back or fail
            note = f"no GPU backend ({type(exc).__name__})"
            arch_name = None
        if arch_name not in (None, "x64", "arm64"):
            if precision == "f64" and arch_name == "metal":
                raise BackendError("the Metal backend has no f64; use precision = 'f32'")
        else:
            if backend == "gpu":
                raise BackendError("backend = 'gpu' was asked for but no CUDA or Vulkan device was found")
            note = (note or "no GPU found") + ": running on the CPU"
            # Taichi has already fallen back to the CPU itself: keep that runtime (a second
            # ti.init would only repeat the start-up); after an exception there is none
            arch_name = arch_name if arch_name in ("x64", "arm64") else None
    elif backend != "cpu":
        raise ValueError(f"backend must be auto, gpu, cpu or numpy, got {backend!r}")
    if arch_name is None:
        threads = cpu_threads or os.cpu_count() or 1
        _ti_init(ti, arch=ti.cpu, cpu_max_num_threads=threads, **common)
        arch_name = ti.lang.impl.current_cfg().arch.name
    result = Backend("taichi", arch_name, precision, note)
    _state.update(key=key, backend=result)
    return result


#: what a batch may take of a GPU whose free memory cannot be read (Vulkan, no nvidia-smi)
UNKNOWN_DEVICE_MEMORY = 2 * 1024**3


def device_memory_free(backend: Backend) -> int | None:
    """Free memory of the GPU the backend runs on, in bytes; None on the CPU (the host's
    memory is the limit there). CUDA: as ``nvidia-smi`` reports it for the first device
    (Taichi runs on that one); any other GPU, or no answer: :data:`UNKNOWN_DEVICE_MEMORY`."""
    if not backend.is_gpu:
        return None
    if backend.arch == "cuda":
        import shutil
        import subprocess

        exe = shutil.which("nvidia-smi")
        if exe:
            try:
                out = subprocess.run([exe, "--query-gpu=memory.free", "--format=csv,noheader,nounits", "-i", "0"],
                                     capture_output=True, text=True, timeout=10, check=True).stdout
                return int(float(out.strip().splitlines()[0]) * 1024**2)
            except (OSError, subprocess.SubprocessError, ValueError, IndexError):
                pass
    return UNKNOWN_DEVICE_MEMORY
