"""The Taichi car step's effective-load form against the stacked Newmark operator W.

Reference: W s of :func:`tbi_taichi.solver.packing.stacked_operators` (the step the numpy
backend takes), a second formulation of the same x_{n+1}: A (R s') with R row-compressed
and A by its decoupled blocks must give it to round-off (1e-12 of the largest term: the two
orders of summation differ, the terms reach 4/dt² M x). The 3D car must split into its 6
vertical and 17 lateral DOF, as its matrices say (the coupling is exactly zero).
"""

import numpy as np
import pytest

from tbi_taichi.solver.packing import decoupled_blocks, pack_train
from tbi_taichi.verification.builders import crh380bl_3d

DT = 1e-3


@pytest.fixture(scope="module")
def packed():
    trains = [crh380bl_3d(cars=2).at_speed(v) for v in (200 / 3.6, 350 / 3.6)]
    return trains, pack_train(trains, DT)


def test_the_3d_car_splits_into_its_vertical_and_lateral_cars(packed):
    trains, pt = packed
    names = trains[0].cars[0].free_dofs
    perm, n0 = decoupled_blocks(pt.mats["A"])
    assert n0 == 6 and sorted(perm.tolist()) == list(range(23))
    assert {names[d].split(".")[1] for d in perm[:n0]} == {"z", "pitch"}
    A = pt.mats["A"][:, perm][:, :, perm]
    assert not A[:, :n0, n0:].any() and not A[:, n0:, :n0].any()
    np.testing.assert_array_equal(pt.mats["A_b0"], A[:, :n0, :n0])
    np.testing.assert_array_equal(pt.mats["A_b1"], A[:, n0:, n0:])


def test_effective_load_step_is_the_stacked_step(packed):
    _, pt = packed
    m = pt.mats
    nf, nu = 23, m["Kp"].shape[2]
    a0, a1, a2 = 4 / DT**2, 2 / DT, 4 / DT
    rng = np.random.default_rng(3)
    perm, n0 = m["A_perm"][0], m["A_b0"].shape[1]
    for t in range(m["W"].shape[0]):
        # a state of the car's own scales: mm, mm/s, m/s², rail inputs of 1 mm
        x, v, a = rng.normal(0, 1e-3, nf), rng.normal(0, 1e-2, nf), rng.normal(0, 1.0, nf)
        u = rng.normal(0, 1e-3, 3 * nu)
        s = np.concatenate([x, v, a, u])
        ref = m["W"][t] @ s
        s2 = np.concatenate([s, a0 * x + a2 * v + a, a1 * x + v])
        ptr, col, val = m["R_ptr"][t], m["R_col"][t], m["R_val"][t]
        r = np.array([val[ptr[k]:ptr[k + 1]] @ s2[col[ptr[k]:ptr[k + 1]]] for k in range(nf)])
        xp = np.concatenate([m["A_b0"][t] @ r[:n0], m["A_b1"][t] @ r[n0:]])
        got = np.empty(nf)
        got[perm] = xp
        scale = np.abs(m["W"][t] * s).max()
        assert np.abs(got - ref).max() <= 1e-12 * scale
        # and R's nonzeros are those of M, C, Kp, Cp: fewer than W's
        assert ptr[-1] < 0.15 * np.count_nonzero(m["W"][t])


def test_a_coupled_operator_stays_one_block():
    rng = np.random.default_rng(4)
    A = rng.normal(size=(2, 5, 5))
    A[:, 4, :] = A[:, :, 4] = 0.0  # a padded DOF
    perm, n0 = decoupled_blocks(A)
    assert n0 == 5 and perm.tolist() == list(range(5))
    A[:, 0, 1:] = A[:, 1:, 0] = 0.0
    perm, n0 = decoupled_blocks(A)
    assert n0 == 1 and perm[0] == 0


def test_union_rows_share_one_pattern_and_give_the_dense_product():
    from tbi_taichi.solver.packing import sparse_rows

    rng = np.random.default_rng(5)
    M = rng.normal(size=(3, 6, 9)) * (rng.random((3, 6, 9)) < 0.4)
    sp = sparse_rows(M, union=True)
    assert (sp["ptr"] == sp["ptr"][0]).all() and (sp["col"] == sp["col"][0]).all()
    assert sp["ptr"][0, -1] == int(np.any(M != 0, axis=0).sum())
    s = rng.normal(size=9)
    for t in range(3):
        got = [sp["val"][t, a:b] @ s[sp["col"][t, a:b]] for a, b in zip(sp["ptr"][t, :-1], sp["ptr"][t, 1:], strict=True)]
        np.testing.assert_allclose(got, M[t] @ s, rtol=0, atol=1e-14)


def test_row_patterns_are_the_union_of_the_types_nonzeros(packed):
    """The Taichi kernel's compile-time patterns of R and Z (``PackedTrain.row_patterns``,
    packed once from the host's operators): row by row, where the row-compressed block starts
    and exactly the columns where some car type has a nonzero (against the dense stacks)."""
    _, pt = packed
    for name in ("R", "Z"):
        dense = pt.mats[name]
        pattern = pt.row_patterns[name]
        assert len(pattern) == dense.shape[1]
        start = 0
        for r, (first, cols) in enumerate(pattern):
            assert first == start
            assert cols == tuple(np.flatnonzero(np.any(dense[:, r] != 0.0, axis=0)).tolist())
            start += len(cols)
