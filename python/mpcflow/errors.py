"""Exception classes of mpcflow. The engine raises them with messages that name the parameter, the
value given and what would be valid."""


class MpcflowError(Exception):
    """Base class of every error mpcflow raises on purpose."""


class ParameterError(MpcflowError, ValueError):
    """A parameter outside its valid range (the message names it, its value and the valid range)."""


class StateError(MpcflowError, ValueError):
    """An array or state of the wrong shape or content."""


class NumericalError(MpcflowError, ArithmeticError):
    """A step produced a non-finite value (the message names the step and the particle), or was
    refused before anything moved because the state lies far beyond the stable range of the time
    step (the message says so and gives the figures)."""


class InternalError(MpcflowError, RuntimeError):
    """A bug in the engine (a Rust panic caught at the boundary); please report it."""


class OutsideBoundsWarning(UserWarning):
    """A run allowed outside the method's bounds (Ma, Sc) by ``run.allow_outside_bounds``."""
