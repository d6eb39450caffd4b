import os

import pytest

os.environ.setdefault("TI_LOG_LEVEL", "warn")
# the reference solver's small dense solves (~100 unknowns a step) run 10x slower when
# OpenBLAS spreads each over threads that compete with Taichi's and pytest's: one thread each
# (read when numpy loads, which is after this file)
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


@pytest.fixture(scope="session")
def small_report_run(tmp_path_factory, taichi_cpu):
    """(Dataset, verdicts, inputs) of test_report's small run (two 2D cars, 2 speeds x 3
    samples), solved once for every report test."""
    from tbi_taichi.checks import evaluate
    from test_report import BRIDGE_TOML

    import tbi_taichi
    from tbi_taichi.config import load_config

    path = tmp_path_factory.mktemp("report") / "bridge.toml"
    path.write_text(BRIDGE_TOML, encoding="utf-8")
    cfg = load_config(path)
    ds = tbi_taichi.run(cfg)
    inputs = cfg.assessment.inputs()
    return ds, evaluate(ds, list(cfg.analysis.codes), inputs=inputs), inputs


@pytest.fixture(scope="session")
def taichi_cpu():
    from tbi_taichi.solver.backend import init

    return init("cpu", "f64")
