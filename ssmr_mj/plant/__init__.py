"""The MuJoCo plant: N MMS robots on contact physics (``mujoco.batch``), driven by wheel torques.

``MujocoBatchPlant`` steps N simulations of one compiled scene with ``mujoco.batch.Batch`` (one
MjData per robot, on a thread pool); each robot has its own wheel friction, pose and torques, and
its results are bit-identical to ``mujoco.mj_step`` on one MjData, whatever N, its position in the
batch or the thread count. ``MujocoPlant`` is the single-robot API of before, a thin facade over
the batch of one.

Frames: ``q = (theta, X, Y)`` world (theta continuous, unwrapped by accumulating yaw increments
every physics step); ``eta = (omega, v_x, v_y)`` at the COM (the chassis origin) in the body's
heading frame (x forward, y left, projected on the floor plane). Wheels in the paper's order
``WHEELS`` = (fl, rl, rr, fr).

Per physics step the batch plant costs ``Batch.step`` plus one compiled kernel (the failure check,
the yaw unwrapping, the body velocity and the wheel speeds of every stepped robot); per sample
``measure`` is one kernel over the batch. Normal forces come from the MJCF's contact sensors
(``fl_contact`` .. ``fr_contact``), since ``mujoco.batch`` does not expose the contact list.
"""

from .batch import MujocoBatchPlant
from .kernels import CONTACT_SENSOR, MJ_ERROR, NONFINITE, yaw_increment
from .single import MujocoPlant, RobotData

__all__ = [
    "CONTACT_SENSOR",
    "MJ_ERROR",
    "NONFINITE",
    "MujocoBatchPlant",
    "MujocoPlant",
    "RobotData",
    "yaw_increment",
]
