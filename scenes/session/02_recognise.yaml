# Session episode 2 of 3: the same can in a new layout (another corner of the room, the robot
# facing another way, other objects around it, evening light). The robot recognises it as the
# "trash_can" it learned in episode 1.
version: 1
name: session-2-recognise
seed: 7
sensor: {profile: kinect, width: 640, height: 480, odometry_noise: false}
lighting: {ambient: 0.25, sun_intensity: 2.0, sun_azimuth_deg: 200, sun_elevation_deg: 35}
robot: {x: -1.5, y: 1.4, yaw_deg: -90.0, camera_pitch_deg: 0.0}
human: {x: -1.0, y: -1.7, gesture: point, target: can, hand: left, wrist_deviation_deg: [0.0, -6.0], elbow_flex_deg: 15.0}
objects:
  - {id: can, class: trash_can, x: -2.0, y: -1.0, yaw_deg: 70}
  - {id: box, class: box, x: -0.2, y: -0.8, yaw_deg: 20}
  - {id: stool, class: stool, x: -0.8, y: -2.9}
