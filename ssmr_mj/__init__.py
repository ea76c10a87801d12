"""ssmr-mj: a MuJoCo testbed for the 4WD skid-steering mobile robot (SSMR) MMS.

Everything that knows MuJoCo or files lives here; pure control laws live in ``controllers``.
"""

__version__ = "0.2.0"
