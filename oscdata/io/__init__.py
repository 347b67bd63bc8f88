"""Files: MCAP episode logs (:mod:`.mcap`), LeRobot v3.0 datasets (:mod:`.lerobot`) and the dataset
directories that hold them.

The dataset level: :mod:`.dataset` (building and reading dataset directories), :mod:`.manifest`
(``manifest.json`` and the card of :mod:`.card`), :mod:`.hashing` (content hash),
:mod:`.validate`, :mod:`.convert`, :mod:`.rosbag_import`; :mod:`.msgtypes` holds the ROS 2 message
types both MCAP and the importer use, :mod:`.atomic` the atomic writes every writer goes through.
``from oscdata.io import open_dataset`` (as every dataset card shows) imports the dataset level on first use.
"""

from __future__ import annotations

from typing import Any


def __getattr__(name: str) -> Any:
    # lazily, so that importing one io module (say io.atomic) does not import every format
    if name == "open_dataset":
        from .dataset import open_dataset

        return open_dataset
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
