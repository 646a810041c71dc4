"""Perception (paper III-A, III-B): the target socket's pose from the head camera and the
cable's point cloud from the wrist camera; ``node.PerceptionNode`` publishes both. See
README.md in this folder for the rules, their defaults and the measured figures."""
