# Benchmark: pointing towards the robot. The target lies between the person and the robot, so the
# arm points almost straight at the Kinect: the finger is foreshortened to a few pixels and the
# direction has to come from depth.
seed: 2401
robot: {x: -1.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -3.0}
human: {x: 2.1, y: 0.1, gesture: point, target: ball, hand: right}   # faces the target: the robot
objects:
  - {id: ball, class: ball, x: 0.3, y: -0.15, color: [0.2, 0.4, 0.85]}
  - {id: bucket, class: bucket, x: 1.3, y: 0.75}
  - {id: stool, class: stool, x: 2.9, y: -0.9}
