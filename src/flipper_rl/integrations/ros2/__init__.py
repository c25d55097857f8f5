"""ROS 2 without ROS: the deployed path's raw sensor messages as rosbag2 bags (the ``rosbags`` library).

:mod:`~flipper_rl.integrations.ros2.bag` holds the topics and the reader;
:mod:`~flipper_rl.integrations.ros2.recorder` the writer (through :mod:`flipper_rl.storage`);
:mod:`~flipper_rl.integrations.ros2.camera_info` the depth cameras' ``CameraInfo`` (intrinsics);
:mod:`~flipper_rl.integrations.ros2.replay` the replay and the episode recorder. Together they record an
episode of the simulated robot as the robot's drivers would publish it, read any such bag back into
:class:`~flipper_rl.deploy.messages.Message` objects and replay an exported policy over it
(``flipper-rl record`` / ``flipper-rl replay``). Neither imports torch; only recording an episode
imports MuJoCo.
"""

from flipper_rl.integrations.ros2.bag import (
    DEFAULT_START_NS,
    REPLAY_TOPICS,
    TOPICS,
    from_ros,
    message_counts,
    read_messages,
    to_ros,
)
from flipper_rl.integrations.ros2.recorder import BagRecorder, check_new_bag
from flipper_rl.integrations.ros2.replay import POLICY_GRID, bag_cameras, compare_commands, record_episode, replay

__all__ = ["DEFAULT_START_NS", "POLICY_GRID", "REPLAY_TOPICS", "TOPICS", "BagRecorder", "bag_cameras", "check_new_bag",
           "compare_commands", "from_ros", "message_counts", "read_messages", "record_episode", "replay", "to_ros"]
