"""Planning in a fresh Python process, so that a plan depends on its inputs only.

Made when, within one process, a second planning run of the same problem could differ from
the first in the last bits (1e-15 to 1e-11): proxsuite's AVX2 build rounds according to where
its arrays lie in memory, which depends on what the process allocated before, and the SQP
carried such differences into the postures. The project now loads proxsuite's generic build
(:mod:`models.deterministic_proxsuite`), and three runs of the mount's plan in one process,
each after other allocations, gave the same postures bit for bit; a fresh interpreter (about
2 s a plan) still isolates a plan from whatever else the process holds.

    python -m expert.plan_process REQUEST RESULT

reads the planner's name ("plan_climb" or "plan_stances") and its keyword arguments (pickled)
from REQUEST and writes the plan, or the planning error, (pickled) to RESULT.
"""

from __future__ import annotations

import pickle
import subprocess
import sys
import tempfile
from pathlib import Path

from expert.plan import Plan
from models.errors import PlanningError

PLANNERS = ("plan_climb", "plan_stances")  # the functions of expert.planner run here


def plan_climb_in_fresh_process(**plan_climb_kwargs) -> Plan:
    """:func:`expert.planner.plan_climb` run in a new interpreter; its errors re-raised here."""
    return _plan_in_fresh_process("plan_climb", plan_climb_kwargs)


def plan_stances_in_fresh_process(**plan_stances_kwargs) -> Plan:
    """:func:`expert.planner.plan_stances` (a given contact sequence, a climb's first stances
    for instance) run in a new interpreter; its errors re-raised here."""
    return _plan_in_fresh_process("plan_stances", plan_stances_kwargs)


def _plan_in_fresh_process(planner: str, kwargs: dict) -> Plan:
    with tempfile.TemporaryDirectory(prefix="plan-") as folder:
        request, result = Path(folder) / "request.pkl", Path(folder) / "result.pkl"
        request.write_bytes(pickle.dumps((planner, kwargs)))
        done = subprocess.run([sys.executable, "-m", "expert.plan_process", str(request),
                               str(result)], capture_output=True, text=True, check=False)
        if done.returncode != 0 or not result.exists():
            raise PlanningError(f"the planning process failed (exit {done.returncode}):\n"
                                f"{done.stderr[-2000:]}")
        outcome = pickle.loads(result.read_bytes())
    if isinstance(outcome, BaseException):
        raise outcome
    return outcome


def main(request_path: str, result_path: str) -> int:
    from expert import planner as planners
    from models.errors import LadderClimbError

    planner, kwargs = pickle.loads(Path(request_path).read_bytes())
    if planner not in PLANNERS:
        raise PlanningError(f"planner {planner!r}; allowed: {PLANNERS}")
    try:
        outcome = getattr(planners, planner)(**kwargs)
    except LadderClimbError as error:  # the caller re-raises it
        outcome = error
    Path(result_path).write_bytes(pickle.dumps(outcome))
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
