# Benchmark: profile view, the person side-on to the camera (facing +y, the robot looks along +x)
# and pointing ahead with the hand nearer the camera (the left): the arm is seen from the side.
seed: 2406
robot: {x: 0.6, y: -0.5, yaw_deg: 10.0, camera_pitch_deg: -8.0}
human: {x: 2.3, y: -0.6, yaw_deg: 90, gesture: point, target: bucket, hand: left}
objects:
  - {id: bucket, class: bucket, x: 2.3, y: 0.4}
  - {id: ball, class: ball, x: 1.3, y: -1.5}
  - {id: stool, class: stool, x: 3.4, y: 0.3}
