# Benchmark: profile view with the hand further from the camera (the right, behind the body's
# silhouette up to the wrist): only the hand and part of the forearm show in front of the chest.
seed: 2407
robot: {x: 0.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -8.0}
human: {x: 2.3, y: -0.6, yaw_deg: 90, gesture: point, target: bucket, hand: right}
objects:
  - {id: bucket, class: bucket, x: 2.2, y: 0.7}
  - {id: ball, class: ball, x: 1.3, y: -1.5}
  - {id: stool, class: stool, x: 3.4, y: 0.3}
