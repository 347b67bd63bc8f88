"""ROS 2 MCAP episode files: the bulk writer, the columnar reader and the integrity check.

``records`` and ``chunks`` parse the bytes, ``file`` opens a file (summary, data section),
``channels`` and ``columns`` decode messages into numpy columns, ``episode`` rebuilds layout
episodes, ``integrity`` checks a file, ``writer`` writes one; ``cdr`` is the vectorised CDR
layout and ``topics`` maps layout fields to ROS 2 topics.
"""

from .columns import Columns, read_columns, read_topic
from .episode import read_episode
from .file import McapFile, McapRecoveryWarning
from .integrity import check_mcap
from .topics import LATENT_TOPIC, TopicData, episode_topics, latent_topic, topic_table
from .writer import WriteResult, write_episode, write_topics

__all__ = [
    "LATENT_TOPIC",
    "Columns",
    "McapFile",
    "McapRecoveryWarning",
    "TopicData",
    "WriteResult",
    "check_mcap",
    "episode_topics",
    "latent_topic",
    "read_columns",
    "read_episode",
    "read_topic",
    "topic_table",
    "write_episode",
    "write_topics",
]
