"""Legged robots: controllers (`JointPD`, `BalanceQP`, `Trot`), the touchdown report and the catalog's scenarios."""

from bundleimpact.legged.balance import BalanceQP
from bundleimpact.legged.control import JointPD
from bundleimpact.legged.scenarios import SCENARIOS, Scenario, ScenarioRun, run_scenario
from bundleimpact.legged.touchdown import Touchdown, TouchdownReport, touchdown_report
from bundleimpact.legged.trot import Trot

__all__ = ["BalanceQP", "SCENARIOS", "Scenario", "ScenarioRun", "Touchdown", "TouchdownReport", "Trot", "run_scenario"]

del JointPD, touchdown_report  # at the top level: bi.JointPD, bi.touchdown_report
