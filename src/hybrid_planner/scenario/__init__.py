"""The scenario: data model, strict files, generators."""

from .io import load_scenario, loads_scenario, scenario_from_dict, write_scenario
from .model import (
    BoxObstacle,
    Crossing,
    Ego,
    GoalRegion,
    PolygonObstacle,
    Road,
    Scenario,
    SensorSpec,
    TrafficVehicle,
    Uncertainty,
)

__all__ = [
    "BoxObstacle", "Crossing", "Ego", "GoalRegion", "PolygonObstacle", "Road", "Scenario",
    "SensorSpec", "TrafficVehicle", "Uncertainty", "load_scenario", "loads_scenario",
    "scenario_from_dict", "write_scenario",
]
