"""Taichi's compile errors keep their source excerpts (backend.py builds them unwrapped).

No ``from __future__ import annotations`` here: Taichi reads a kernel's annotations as objects.
"""

import pytest


def test_a_kernel_that_fails_to_compile_is_still_named_by_file_line_and_source(taichi_cpu):
    """The source excerpts of Taichi's compile errors are built unwrapped (backend.py: 0.85 s
    of a first solve went into wrapping the excerpt of every node compiled): a kernel that
    fails still names its file, its line and shows the offending source line under a caret."""
    import taichi as ti
    from taichi.lang.ast import ast_transformer_utils

    from tbi_taichi.solver.backend import _Unwrapped

    assert ast_transformer_utils.TextWrapper is _Unwrapped

    @ti.kernel
    def broken(a: ti.types.ndarray()):
        for i in range(a.shape[0]):
            a[i] = undefined_name_here  # noqa: F821

    with pytest.raises(Exception) as err:
        broken(ti.ndarray(ti.f64, shape=(3,)))
    text = str(err.value)
    assert "test_taichi_compile_errors.py" in text and "undefined_name_here" in text
    line = next(k for k, s in enumerate(open(__file__, encoding="utf-8"), 1) if "a[i] = undefined_name_here" in s)
    assert f"line {line}" in text and "^" in text
