"""Read MCAP files, rosbag2 folders and ROS 1 bags into a :class:`legid.recording.Recording`.

The only package that imports the ``mcap`` and ``rosbags`` readers. Fixed-layout messages are
decoded with vectorized numpy (:mod:`legid.io.cdr`); everything else message by message.
"""

from legid.io.mcap_index import LogIndex, log_index
from legid.io.mcap_reader import iter_raw_messages
from legid.io.reader import list_topics, open_log, read_recording
from legid.io.topics import TopicMap

__all__ = [
    "LogIndex",
    "TopicMap",
    "iter_raw_messages",
    "list_topics",
    "log_index",
    "open_log",
    "read_recording",
]
