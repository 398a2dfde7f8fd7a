"""The built-in 2-D simulator: scenarios, the changing world, the robot and its sensors."""

from .scenario import NavigationSpec, Scenario, load_scenario, parse_scenario
from .simulator import SimSummary, simulate
from .world import World

__all__ = ["NavigationSpec", "Scenario", "SimSummary", "World", "load_scenario", "parse_scenario",
           "simulate"]
