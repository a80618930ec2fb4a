"""The whole job on an unseen scene: maps from the robot's own scans, plans on them,
replanning as the map grows, exploring towards a goal not yet seen.

run_mission(Scene, MissionOptions) -> MissionResult        (omnijump.mission.run)
run_scene(Scene, MissionOptions, out) -> (MissionResult, report) (omnijump.mission.report)
transfer_plan(Plan, Terrain) -> Plan | reason              (omnijump.mission.transfer)
map_change(...) -> MapChange; viewpoints(...)              (omnijump.mission.explore)
"""

from omnijump.mission.explore import ExploreConfig, MapChange, map_change, viewpoints
from omnijump.mission.report import run_scene, write_mission_report
from omnijump.mission.run import MissionOptions, MissionResult, run_mission
from omnijump.mission.transfer import transfer_plan

__all__ = [
    "ExploreConfig",
    "MapChange",
    "MissionOptions",
    "MissionResult",
    "map_change",
    "run_mission",
    "run_scene",
    "transfer_plan",
    "viewpoints",
    "write_mission_report",
]
