"""rosbag2-compatible MCAP bags without rosbag2: pure core, no rclpy.

Modules: :mod:`.schema` (ros2msg definitions from the ament index), :mod:`.metadata`
(metadata.yaml and QoS YAML as rosbag2 Jazzy writes them), :mod:`.writer` (BagWriter),
:mod:`.reader` (BagReader, decoding, numpy arrays per topic), :mod:`.reindex` (recovery of
a file left by a killed recorder).
"""
