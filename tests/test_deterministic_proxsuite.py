"""proxsuite's solutions repeat bit for bit (models.deterministic_proxsuite loads its generic
build).

The data: the controller's QP at two consecutive ticks of a climb (tasks-v0 LadderClimb-v0
seed 1007, 11.7 s in: 98 variables, 20 equalities, 49 inequalities and the box), the second
warm-started from the first, as expert.whole_body_qp solves them. With proxsuite 0.8.0's
AVX2 build, the second tick's solution came out 7e-14 apart with the inputs 0, 16 or 32 bytes
from a 64-byte boundary against 8 or 48, and from one call to the next with the same inputs.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from models.deterministic_proxsuite import GENERIC_BUILD, loaded_build, proxsuite

DATA = Path(__file__).parent / "data" / "controller_qp_two_ticks.npz"
INPUTS = ("H", "g", "A", "b", "C", "lower", "upper", "l_box", "u_box")
ALIGNMENT_BYTES = 64


def at_offset(array: np.ndarray, offset_bytes: int) -> np.ndarray:
    """A copy of ``array`` whose data starts ``offset_bytes`` past a 64-byte boundary."""
    items = ALIGNMENT_BYTES // 8
    buffer = np.zeros(array.size + 2 * items)
    start = (-(buffer.ctypes.data // 8)) % items + offset_bytes // 8
    copy = buffer[start:start + array.size].reshape(array.shape)
    copy[...] = array
    assert copy.ctypes.data % ALIGNMENT_BYTES == offset_bytes
    return copy


def solve_two_ticks(offset_bytes: int) -> np.ndarray:
    """The second tick's solution, warm-started from the first (the controller's settings),
    every input read afresh and placed ``offset_bytes`` past a 64-byte boundary."""
    data = np.load(DATA)
    ticks = [[at_offset(data[f"{name}_{tick}"], offset_bytes) for name in INPUTS]
             for tick in (0, 1)]
    n, n_eq, n_in = ticks[0][0].shape[0], ticks[0][2].shape[0], ticks[0][4].shape[0]
    solver = proxsuite.proxqp.dense.QP(
        n, n_eq, n_in, True, dense_backend=proxsuite.proxqp.dense.DenseBackend.PrimalDualLDLT)
    solver.settings.eps_abs = 1e-6
    solver.settings.max_iter_in = 20
    solver.settings.max_iter = 200
    solver.settings.verbose = False
    solver.init(*ticks[0])
    solver.solve()
    solver.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    solver.update(*ticks[1])
    solver.solve()
    assert solver.results.info.status == proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED
    return solver.results.x.copy()


def test_the_generic_build_is_loaded():
    assert loaded_build(proxsuite) == GENERIC_BUILD


def test_a_solve_gives_the_same_bits_wherever_its_arrays_lie():
    reference = solve_two_ticks(0)
    held = []
    for round_ in range(3):
        held += [np.ones(7 * k + round_ + 1) for k in range(40)]  # shifts later allocations
        for offset in (0, 8, 16, 32, 48):
            np.testing.assert_array_equal(solve_two_ticks(offset), reference)
    assert np.abs(reference).max() > 1e-3  # a real solution, not zeros


def test_proxsuite_imported_first_is_reported():
    code = ("import warnings, proxsuite\n"
            "with warnings.catch_warnings(record=True) as caught:\n"
            "    warnings.simplefilter('always')\n"
            "    import models.deterministic_proxsuite\n"
            "print(models.deterministic_proxsuite.loaded_build(proxsuite))\n"
            "print([str(w.message) for w in caught])\n")
    build, messages = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True,
        cwd=Path(__file__).parents[1]).stdout.splitlines()
    if build != GENERIC_BUILD:  # a CPU with AVX2 or AVX-512: proxsuite chose that build
        assert "may not give the same rollout bit for bit" in messages
    else:
        assert messages == "[]"
