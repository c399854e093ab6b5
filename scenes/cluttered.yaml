# Cluttered: eight objects around the person; the target has neighbours close to the ray.
seed: 404
robot: {x: -0.5, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -6.0}
lighting: {ambient: 0.25, sun_intensity: 4.0, sun_azimuth_deg: -60, sun_elevation_deg: 45}
human: {x: 2.6, y: 0.1, gesture: point, target: bucket, hand: left, wrist_deviation_deg: [-5.0, 10.0]}
objects:
  - {id: bucket, class: bucket, x: 1.5, y: -0.7}
  - {id: box, class: box, x: 0.6, y: -1.6, yaw_deg: 25}
  - {id: ball, class: ball, x: 1.2, y: 0.1}
  - {id: bottle, class: bottle, x: 1.9, y: -0.1}
  - {id: cone, class: traffic_cone, x: 2.3, y: -1.4}
  - {id: can, class: trash_can, x: 3.4, y: -0.8}
  - {id: chair, class: chair, x: 3.5, y: 1.2, yaw_deg: 200}
  - {id: stool, class: stool, x: 1.7, y: 1.1}
