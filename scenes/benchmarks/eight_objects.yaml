# Benchmark: eight objects within 0.4 m of each other (a 2 x 4 grid, centres 0.38 m apart; the
# footprints keep the scene loader's 5 cm gap). The target (the bucket, front row) has neighbours on
# three sides: target selection needs the ray to within a few degrees.
seed: 2404
robot: {x: -1.2, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: 0.0}
human: {x: 2.4, y: 0.75, gesture: point, target: bucket, hand: right}
objects:
  - {id: ball, class: ball, x: 1.3, y: -0.95, scale: 0.9}
  - {id: bucket, class: bucket, x: 1.3, y: -0.57, scale: 0.8}
  - {id: bottle, class: bottle, x: 1.3, y: -0.19}
  - {id: demijohn, class: demijohn, x: 1.3, y: 0.19, scale: 0.7}
  - {id: can, class: trash_can, x: 1.68, y: -0.95, scale: 0.65}
  - {id: stool, class: stool, x: 1.68, y: -0.57, scale: 0.65}
  - {id: lamp, class: lamp, x: 1.68, y: -0.19, scale: 0.65}
  - {id: cone, class: traffic_cone, x: 1.68, y: 0.19, scale: 0.5}
