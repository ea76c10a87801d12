"""The recording's names: app id, timeline, file name, the contract entity paths, colours."""

from __future__ import annotations

#: Rerun application id of every recording.
APP_ID = "ssmr-mj"
#: Name of the timeline (a duration: simulation time [s]).
TIMELINE = "sim_time"
#: File name of the recording inside a run folder.
RECORDING_NAME = "recording.rrd"

#: Contract entity paths.
ENTITIES: dict[str, str] = {
    "floor": "world/floor",
    "patches": "world/patches",
    "reference": "world/reference",
    "robot": "world/robot",
    "trail": "world/trail",
    "icr": "world/icr",
    "wheel_contacts": "world/wheel_contacts",
    "errors": "plots/errors",
    "velocities": "plots/velocities",
    "aux": "plots/aux",
    "icr_plot": "plots/icr",
    "zs": "plots/zs",
    "torques": "plots/torques",
    "wheels": "plots/wheels",
    "wheels_mu": "plots/wheels/mu",
    "scaling": "plots/scaling",
    "friction": "plots/friction",
    "limit": "plots/limit",
}

_C_THETA = (31, 119, 180)
_C_X = (255, 127, 14)
_C_Y = (44, 160, 44)
_C_CMD = ((120, 170, 220), (255, 190, 130))
_C_WHEEL = ((214, 39, 40), (148, 103, 189), (140, 86, 75), (227, 119, 194))
_C_BOUND = (128, 128, 128)
