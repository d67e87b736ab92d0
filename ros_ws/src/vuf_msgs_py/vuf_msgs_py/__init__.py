"""Topic names, message types, QoS profiles, labelled-array layouts and rosbag2 schema helpers: the vuf-force graph's single source of truth."""
