"""The physical world: the PyBullet client, the robot, the floor objects and the Simulation that renders them."""
