"""One topic selection for record, play and filter, as rosbag2 selects topics (no rclpy at import)."""

from __future__ import annotations

import re
from dataclasses import dataclass

from cell_common.errors import ConfigError


def check_patterns(*patterns: str) -> None:
    """ConfigError naming the first pattern that is not a regular expression."""
    for pattern in patterns:
        try:
            re.compile(pattern)
        except re.error as error:
            raise ConfigError(f'bad regular expression {pattern!r}: {error}') from None


@dataclass(frozen=True)
class Selection:
    """Which topics to record, play or copy, as rosbag2 selects them: ``topics`` by name, or the names ``regex``
    matches in full, or ``all``; minus the names ``exclude`` matches in full; hidden topics only
    with ``include_hidden``."""

    topics: tuple[str, ...] = ()
    regex: str = ''
    all: bool = False
    exclude: str = ''
    include_hidden: bool = False

    def selects(self, name: str) -> bool:
        """Whether the name is selected, hidden or not."""
        if self.exclude and re.fullmatch(self.exclude, name):
            return False
        return self.all or name in self.topics or bool(self.regex and re.fullmatch(self.regex, name))

    def matches(self, name: str) -> bool:
        """Whether a live topic is recorded: selected, and not hidden unless ``include_hidden``."""
        from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden  # noqa: PLC0415 (as rosbag2 asks)

        return self.selects(name) and (self.include_hidden or not topic_or_service_is_hidden(name))

    @classmethod
    def named_or_all(cls, topics: tuple[str, ...] = (), regex: str = '', exclude: str = '') -> Selection:
        """What play and filter select: the named topics and the regex's, or every topic if neither is given."""
        return cls(topics, regex, not topics and not regex, exclude)
