# Benchmark: a 30 deg wrist deviation (radial/ulnar; the sampler draws up to about 15): the index
# finger is 30 deg off the forearm, so the arm axis is a poor estimate of the pointing direction.
seed: 2403
robot: {x: 0.8, y: 0.0, yaw_deg: 2.0, camera_pitch_deg: -8.0}
human: {x: 2.6, y: 0.5, gesture: point, target: bucket, hand: right, wrist_deviation_deg: [0.0, 30.0]}
objects:
  - {id: bucket, class: bucket, x: 2.3, y: -0.3}
  - {id: chair, class: chair, x: 3.1, y: -0.9, yaw_deg: 150}
  - {id: ball, class: ball, x: 1.2, y: 1.0}
