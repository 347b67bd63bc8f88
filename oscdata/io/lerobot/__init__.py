"""LeRobot v3.0 datasets with pyarrow alone: a streaming writer, a reader and a validator.

``features`` maps layout fields to LeRobot features and parquet types, ``stats`` computes the
statistics as lerobot does, ``writer`` and ``reader`` move episodes in and out, ``validate``
(with ``validate_data``, ``validate_meta`` and their shared ``findings``) checks a dataset root.
"""

from .features import features_for_layout
from .reader import LeRobotReader, read_lerobot
from .validate import validate_lerobot
from .writer import LeRobotWriter, write_lerobot

__all__ = [
    "LeRobotReader",
    "LeRobotWriter",
    "features_for_layout",
    "read_lerobot",
    "validate_lerobot",
    "write_lerobot",
]
