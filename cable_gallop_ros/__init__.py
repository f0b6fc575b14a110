"""Dry-galloping stability monitor for stay cables (ROS 2 Jazzy)."""

__version__ = "0.1.0"
