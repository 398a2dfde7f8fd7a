"""The log contract: write and read ``log.mcap`` (ROS 2 MCAP)."""

from ..errors import LogError
from .reader import LogReader, TopicInfo, open_log
from .writer import LogWriter

__all__ = ["LogError", "LogReader", "LogWriter", "TopicInfo", "open_log"]
