"""Topic names of the Foxglove channels (the shipped layout refers to these).

Frames of the bus contract and of the drive families are on ``/can/<DBC message name>``
(ODrive: the names of the rendered CANSimple DBC, e.g. ``/can/Axis2_Heartbeat``); the
other topics are below.
"""

from __future__ import annotations

__all__ = ["RAW", "LOG", "TF", "ROBOT", "PATHS", "FIXES", "JOINTS", "CONTROLLER", "MOTEUS",
           "ESTIMATE", "TRUTH", "TRACKING", "WORLD", "SHELL", "PENDULUM", "SHELL_TRUE",
           "PENDULUM_TRUE", "message_topic"]

RAW = "/can/raw"                 # every frame: id, dlc, data, flags, direction
LOG = "/log"                     # foxglove.Log: states, faults, commands, rejections
TF = "/tf"                       # foxglove.FrameTransform: world -> shell -> pendulum
ROBOT = "/scene/robot"           # foxglove.SceneUpdate: shell sphere, pendulum rod and bob
PATHS = "/scene/paths"           # foxglove.SceneUpdate: reference and driven paths
FIXES = "/scene/fixes"           # foxglove.SceneUpdate: position fixes as points
JOINTS = "/robot/joints"         # joint angles and torques, whatever the drive family
CONTROLLER = "/controller/status"  # state and fault by name, counters
MOTEUS = "/drives/moteus"        # + /<joint>/reply or /<joint>/command
ESTIMATE = "/robot/estimate"     # the controller's estimate (replayed, or the demo's)
TRUTH = "/robot/true"            # the emulator's true state (hil-bench demo only)
TRACKING = "/robot/tracking"     # reference, tracking and estimation errors

WORLD, SHELL, PENDULUM = "world", "shell", "pendulum"
SHELL_TRUE, PENDULUM_TRUE = "shell_true", "pendulum_true"


def message_topic(name: str) -> str:
    """The topic of a DBC message's decoded frames."""
    return f"/can/{name}"
