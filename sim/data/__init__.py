"""Datasets and recordings: dataset generation and verification, COCO annotations, ROS 2 bags."""
