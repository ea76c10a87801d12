"""The package's own exception types. Every message is one line naming what is wrong and where."""


class SsmrError(Exception):
    """Base class of every error raised by ssmr_mj on bad input or failed runs."""


class ModelError(SsmrError):
    """A missing or malformed MJCF file, or a scene without the expected named elements."""


class NameNotFoundError(ModelError, KeyError):
    """A body, joint, geom, actuator or site name that the compiled model does not have."""

    def __str__(self) -> str:  # KeyError would repr() the message
        return str(self.args[0]) if self.args else ""


class InputError(SsmrError, ValueError):
    """A value given to the plant or runner is not finite, not positive, or out of range."""


class ScenarioError(SsmrError, ValueError):
    """A scenario file is malformed, has an unknown key, a wrong type or a value out of range."""


class SweepError(ScenarioError):
    """A bad sweep file, a generated scenario the loader refuses, or a bad out folder."""


class SimulationError(SsmrError):
    """A run diverged: a MuJoCo warning, a NaN, or an unstable state."""
