"""pipeline: hexpath's I/O edge: read logs and maps, build the obstacle map, write MCAP, rerun, JSON and PNG.

Ingestion (this stage of the flow: log / map file -> raster or obstacle points for hexgrid):
:class:`LogReader` reads .mcap, rosbag2 (.db3/.mcap, directories or bare files) and ROS 1 .bag
through rosbags; :mod:`pipeline.maps` reads map_server maps exactly as map_server does, .hexmap
grids and .pcd/.ply clouds; :mod:`pipeline.messages` decodes PointCloud2 / LaserScan /
OccupancyGrid / poses to numpy; :class:`TransformBuffer` answers TF queries over a whole log;
:func:`load_map`, :func:`build_map_from_log`, :func:`vehicle_pose` and :func:`last_goal` are the
calls the CLI makes; :func:`map_snapshots` and :func:`pose_lookup` serve replay from one pass. Every failure is a :class:`PipelineError` with a one-line message.

:func:`run` plans on a log or map file from Python (a notebook) and returns the same
:class:`planner.PlanResult` the ``hexpath`` command writes; the configuration is
:class:`pipeline.config.Config`.
"""

from .errors import (
    AmbiguousTopic,
    CorruptLog,
    EmptyCloud,
    InputNotFound,
    MapFormatError,
    MessageFormatError,
    NoFreeCell,
    NoMapData,
    PipelineError,
    TopicNotFound,
    TransformNotFound,
    UnsupportedInput,
)
from .mapping import (
    CloudConfig,
    MapData,
    build_map_from_log,
    last_goal,
    load_map,
    map_snapshots,
    pose_lookup,
    vehicle_pose,
)
from .maps import read_cloud, read_hexmap, read_map_yaml, write_hexmap
from .messages import StampedPose2D
from .sources import LogMessage, LogReader, TopicInfo, read_messages
from .runner import run
from .tf import TransformBuffer, read_transforms

__all__ = [
    "AmbiguousTopic",
    "CloudConfig",
    "CorruptLog",
    "EmptyCloud",
    "InputNotFound",
    "LogMessage",
    "LogReader",
    "MapData",
    "MapFormatError",
    "MessageFormatError",
    "NoFreeCell",
    "NoMapData",
    "PipelineError",
    "StampedPose2D",
    "TopicInfo",
    "TopicNotFound",
    "TransformBuffer",
    "TransformNotFound",
    "UnsupportedInput",
    "build_map_from_log",
    "last_goal",
    "load_map",
    "map_snapshots",
    "pose_lookup",
    "read_cloud",
    "read_hexmap",
    "read_map_yaml",
    "read_messages",
    "read_transforms",
    "run",
    "vehicle_pose",
    "write_hexmap",
]
