"""Typed errors of the control laws."""


class ControllerError(ValueError):
    """A control-law parameter or state is outside its domain.

    The message names the parameter (or state) and the value that was refused.
    """
