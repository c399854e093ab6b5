# Benchmark: a partly hidden target. A bucket stands between the robot and the pointed-at trash can,
# hiding its lower half from the camera: the target's visible pixels are a fraction of its box.
seed: 2408
robot: {x: 0.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -10.0}
human: {x: 2.4, y: 0.5, gesture: point, target: can, hand: right}
objects:
  - {id: can, class: trash_can, x: 2.0, y: -0.55}
  - {id: bucket, class: bucket, x: 1.45, y: -0.37}
  - {id: cone, class: traffic_cone, x: 1.2, y: 0.9}
