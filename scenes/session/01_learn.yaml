# Session episode 1 of 3 (`pointcog run scenes/session`): the demo scene. The person points at the
# trash can; the memory is empty, so the robot answers "new", drives an orbit round the can and
# learns it under the name the person gives ("trash_can").
# The three scenes share seed 7 and the can's id, so they show the same can (an object's shape and
# colour come from the scene seed and its id) and the same person; the layouts and lights differ.
version: 1
name: session-1-learn
seed: 7
sensor: {profile: kinect, width: 640, height: 480, odometry_noise: false}
lighting: {ambient: 0.35, sun_intensity: 3.0, sun_azimuth_deg: 30, sun_elevation_deg: 60}
robot: {x: 0.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -5.0}
human: {x: 3.0, y: 0.35, gesture: point, target: can, hand: right, wrist_deviation_deg: [0.0, 8.0], elbow_flex_deg: 10.0}
objects:
  - {id: can, class: trash_can, x: 2.1, y: -0.6, yaw_deg: 0}
  - {id: chair, class: chair, x: 3.4, y: -1.2, yaw_deg: 120}
  - {id: ball, class: ball, x: 1.9, y: 0.55, color: [0.9, 0.2, 0.15]}
  - {id: cone, class: traffic_cone, x: 3.7, y: 1.3}
