"""proxsuite loaded with its generic build, whose solutions repeat bit for bit.

At its first import, proxsuite's package loads the widest of its three builds of the bindings
the CPU runs: AVX-512, AVX2 or generic (SSE2). The AVX2 build's dense solver rounds according
to where its inputs and its own workspace lie in memory: the controller's warm-started QP of
two ticks of a climb (``tests/data/controller_qp_two_ticks.npz``) came out 7e-14 apart from one
call to the next in one process, even with its inputs copied to 64-byte boundaries. Through
the controller, the same seed's rollout then parted after about 2300 ticks from one run of the
same command to the next (each run's PYTHONHASHSEED shifts the allocations), and benchmark
figures moved with unrelated code. The generic build gives the same bits in every layout
(``tests/test_deterministic_proxsuite.py``); the cost is in ``benchmarks/controller_speed.py``.

The project's modules import proxsuite from here (``from models.deterministic_proxsuite import
proxsuite``). Imported after proxsuite itself was, this module can no longer choose the build:
it warns that rollouts may not repeat.
"""

from __future__ import annotations

import sys
import types
import warnings

GENERIC_BUILD = "proxsuite.proxsuite_pywrap"
_CHOOSER = "proxsuite.instructionset"  # what proxsuite's __init__ asks which build to load


def _import_generic_build() -> types.ModuleType:
    if "proxsuite" not in sys.modules:
        # proxsuite's __init__ picks its build with instructionset.has_AVX512F / has_AVX2:
        # answered "no" for that one import, it loads the generic build.
        chooser = types.ModuleType(_CHOOSER)
        chooser.has_AVX512F = chooser.has_AVX2 = lambda: False
        sys.modules[_CHOOSER] = chooser
        try:
            import proxsuite
        finally:
            del sys.modules[_CHOOSER]
    import proxsuite

    if loaded_build(proxsuite) != GENERIC_BUILD:
        warnings.warn(
            f"proxsuite was imported before models.deterministic_proxsuite and runs its "
            f"{loaded_build(proxsuite)} build, whose solutions depend on memory layout: the "
            "same seed may not give the same rollout bit for bit. Import ladder_env or expert "
            "before proxsuite.", RuntimeWarning, stacklevel=3)
    return proxsuite


def loaded_build(module: types.ModuleType) -> str:
    """The name of the bindings ``module`` (the proxsuite package) routes to."""
    return getattr(getattr(module, "_submodule", None), "__name__", "unknown")


proxsuite = _import_generic_build()
