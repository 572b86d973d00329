"""What a bag is made of: the layout's constants, and a topic and a message as a bag keeps them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

METADATA_FILE = 'metadata.yaml'
METADATA_VERSION = 9
ROOT_KEY = 'rosbag2_bagfile_information'
DEFAULT_CHUNK_SIZE = 768 * 1024
SEPARATOR = '=' * 80
INFINITE_DURATION = {'sec': 9223372036, 'nsec': 854775807}
LIBRARY = 'cell_bag (rosbag2 jazzy compatible)'  # the MCAP header's library field


@dataclass(frozen=True)
class TopicInfo:
    """A topic as a bag keeps it."""

    name: str
    type: str  # pkg/msg/Type
    offered_qos_profiles: list[dict[str, Any]] = field(default_factory=list)
    type_description_hash: str = ''
    serialization_format: str = 'cdr'


@dataclass(frozen=True)
class BagMessage:
    topic: str
    data: bytes
    log_time_ns: int  # received
    publish_time_ns: int  # sent (source timestamp)
