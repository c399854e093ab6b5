# Benchmark: a non-pointing gesture (fist) facing the robot: no pointing ray; the gesture classifier
# must say "not pointing" and nothing downstream may pick a target.
seed: 2410
robot: {x: -0.6, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -10.0}
human: {x: 2.2, y: 0.0, yaw_deg: 180, gesture: fist, hand: right}   # yaw 180: facing the robot
objects:
  - {id: can, class: trash_can, x: 1.4, y: -0.8}
  - {id: ball, class: ball, x: 1.3, y: 0.8}
