"""The project's exception hierarchy: every error the package raises on purpose derives from
:class:`LadderClimbError`, and errors about bad user input also derive from :class:`ValueError`,
so callers can catch either."""


class LadderClimbError(Exception):
    """Base class of every error raised on purpose by this project."""


class InvalidLadderSpecError(LadderClimbError, ValueError):
    """A ladder specification or preset name that cannot describe a real ladder."""


class InvalidRobotOptionError(LadderClimbError, ValueError):
    """A robot-model option (gripper preset, compliance stiffness, ...) out of its range."""


class InvalidEnvOptionError(LadderClimbError, ValueError):
    """An environment option that does not exist or is out of its range."""


class InvalidActionError(LadderClimbError, ValueError):
    """An action of the wrong shape, or with NaN or infinite entries."""


class DisplayUnavailableError(LadderClimbError, RuntimeError):
    """render_mode="human" without a display (GLFW cannot open a window)."""


class InvalidObservationError(LadderClimbError, ValueError):
    """An observation of the wrong size, or with NaN or infinite sensor values."""


class ControllerError(LadderClimbError):
    """A whole-body controller misused: an unknown frame or task, a task of the wrong size."""


class PlanningError(LadderClimbError, ValueError):
    """A contact plan asked for with bad input: an unknown limb or surface, a rung that the
    ladder lacks, a contact sequence whose stances do not follow from one another, a malformed
    plan file."""


class PlanInfeasibleError(LadderClimbError):
    """The planner found no statically stable posture for a stance of the sequence.

    Attributes:
        report: the :class:`expert.planner.InfeasibilityReport` naming the first stance that
            failed and the constraint that would not hold.
    """

    def __init__(self, report) -> None:
        super().__init__(str(report))
        self.report = report


class PlanningBudgetError(LadderClimbError):
    """The planner spent its budget of SQP iterations (``PlannerSettings.max_total_iterations``)
    before finding a plan: a ladder it may not solve at all, stopped in bounded time."""
