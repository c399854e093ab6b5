"""sim: the simulated world (Turtlebot, Kinect, pointing human, floor objects), scenes and CLI."""

__version__ = "0.1.0"
