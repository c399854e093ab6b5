# Benchmark: the left hand points (the sampler's persons use the right hand about half the time; a
# method with a right-hand prior fails here first).
seed: 2402
robot: {x: 0.3, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -6.0}
human: {x: 2.1, y: 0.3, yaw_deg: 200, gesture: point, target: can, hand: left}   # facing the robot, the can to the left
objects:
  - {id: can, class: trash_can, x: 1.6, y: -0.7}
  - {id: cone, class: traffic_cone, x: 2.9, y: -0.6}
  - {id: stool, class: stool, x: 1.4, y: 1.0}
