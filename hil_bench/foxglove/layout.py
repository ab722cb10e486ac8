"""The Foxglove layout shipped with the project (``layout.json`` beside this file).

:func:`build_layout` makes it in the format the Foxglove app exports and imports
(``configById`` + a ``layout`` tree of splits); ``layout.json`` is its output, and a
test keeps the two equal and checks that every topic the layout names is one the
exporter writes. Regenerate with ``python -m hil_bench.foxglove.layout``.

Panels: the robot in 3D (following the estimated shell), joint torques (commanded and
applied), pendulum angles, tracking error (as the controller sees it and, for a demo
run, the true one), estimator health (estimation errors of a demo run, frames rejected,
IMU flags, degraded flag), the controller's state over time, the log, and the raw frames.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from firmware_py.foxglove import topics as tp

__all__ = ["LAYOUT_PATH", "build_layout", "layout_topics", "write_layout"]

LAYOUT_PATH = Path(__file__).with_name("layout.json")


def _series(value: str, label: str, color: str | None = None) -> dict[str, Any]:
    out: dict[str, Any] = {"value": value, "enabled": True, "timestampMethod": "receiveTime",
                           "label": label}
    if color:
        out["color"] = color
    return out


def _plot(title: str, series: list[dict[str, Any]]) -> dict[str, Any]:
    return {"paths": series, "showXAxisLabels": True, "showYAxisLabels": True,
            "showLegend": True, "legendDisplay": "floating", "showPlotValuesInLegend": False,
            "isSynced": True, "xAxisVal": "timestamp", "sidebarDimension": 240,
            "foxglovePanelTitle": title}


def _split(direction: str, first: Any, second: Any, percent: float = 50) -> dict[str, Any]:
    return {"direction": direction, "first": first, "second": second,
            "splitPercentage": percent}


def build_layout() -> dict[str, Any]:
    """The layout as a JSON-ready dict."""
    j = tp.JOINTS
    config: dict[str, Any] = {
        "3D!robot": {
            "followTf": tp.SHELL, "followMode": "follow-position",
            "scene": {"enableStats": False, "transforms": {"showLabel": False}},
            "cameraState": {"distance": 3.0, "perspective": True, "phi": 55.0,
                            "thetaOffset": 45.0, "targetOffset": [0, 0, 0],
                            "target": [0, 0, 0], "targetOrientation": [0, 0, 0, 1],
                            "fovy": 45, "near": 0.01, "far": 5000},
            "topics": {tp.ROBOT: {"visible": True}, tp.PATHS: {"visible": True},
                       tp.FIXES: {"visible": True}},
            "layers": {"grid": {"visible": True, "layerId": "foxglove.Grid",
                                "frameId": tp.WORLD, "size": 10, "divisions": 20,
                                "lineWidth": 1, "color": "#248eff", "position": [0, 0, 0],
                                "rotation": [0, 0, 0], "order": 1}},
            "foxglovePanelTitle": "Robot"},
        "Plot!torques": _plot("Joint torques [N m]", [
            _series(f"{j}.tau_cmd1", "tau1 commanded"), _series(f"{j}.tau_cmd2", "tau2 commanded"),
            _series(f"{j}.tau_applied1", "tau1 applied"),
            _series(f"{j}.tau_applied2", "tau2 applied")]),
        "Plot!pendulum": _plot("Pendulum angles [rad]", [
            _series(f"{j}.q1", "q1 (encoder)"), _series(f"{j}.q2", "q2 (encoder)"),
            _series(f"{tp.TRUTH}.q1", "q1 true"), _series(f"{tp.TRUTH}.q2", "q2 true")]),
        "Plot!tracking": _plot("Tracking error [m]", [
            _series(f"{tp.TRACKING}.error_estimate", "as the controller sees it"),
            _series(f"{tp.TRACKING}.error_true", "true (demo)")]),
        "Plot!estimator": _plot("Estimator health", [
            _series(f"{tp.TRACKING}.estimation_error", "position error vs truth [m]"),
            _series(f"{tp.TRACKING}.attitude_error", "attitude error vs truth [rad]"),
            _series(f"{tp.CONTROLLER}.frames_rejected", "frames rejected"),
            _series(f"{tp.message_topic('ImuGyro')}.Status", "IMU flags"),
            _series(f"{tp.message_topic('ControllerStatus')}.Degraded", "degraded")]),
        "StateTransitions!state": {
            "paths": [{"value": f"{tp.CONTROLLER}.state", "timestampMethod": "receiveTime",
                       "label": "controller"},
                      {"value": f"{tp.message_topic('MotorStatus_M0')}.State_name",
                       "timestampMethod": "receiveTime", "label": "motor 0"},
                      {"value": f"{tp.message_topic('MotorStatus_M1')}.State_name",
                       "timestampMethod": "receiveTime", "label": "motor 1"}],
            "isSynced": True, "showPoints": True, "foxglovePanelTitle": "States"},
        "RosOut!log": {"searchTerms": [], "minLogLevel": 1, "topicToRender": tp.LOG,
                       "foxglovePanelTitle": "Log"},
        "RawMessages!raw": {"topicPath": tp.RAW, "diffEnabled": False,
                            "diffMethod": "custom", "diffTopicPath": "",
                            "showFullMessageForDiff": False, "expansion": "all",
                            "foxglovePanelTitle": "Raw frames"},
    }
    plots = _split("column", _split("row", "Plot!torques", "Plot!pendulum"),
                   _split("row", "Plot!tracking", "Plot!estimator"), 50)
    right = _split("column", plots, _split("row", "StateTransitions!state",
                                           _split("row", "RosOut!log", "RawMessages!raw", 60),
                                           35), 70)
    return {"configById": config, "globalVariables": {}, "userNodes": {},
            "playbackConfig": {"speed": 1}, "layout": _split("row", "3D!robot", right, 40)}


def layout_topics(layout: dict[str, Any]) -> set[str]:
    """Every topic a layout's panels name (message paths cut at their first dot)."""
    found: set[str] = set()
    for panel in layout["configById"].values():
        for series in panel.get("paths", []):
            found.add(series["value"].split(".", 1)[0])
        found.update(panel.get("topics", {}))
        for key in ("topicToRender", "topicPath"):
            if panel.get(key):
                found.add(panel[key].split(".", 1)[0])
    return found


def write_layout(path: Path = LAYOUT_PATH) -> Path:
    """Write :func:`build_layout` as indented JSON."""
    path.write_text(json.dumps(build_layout(), indent=2) + "\n")
    return path


if __name__ == "__main__":
    print(write_layout())
