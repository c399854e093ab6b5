# Session episode 3 of 3: the person points at a bucket, a class the robot has never seen (the
# can stands nearby). Its memory answers "not recognised", so the robot learns the bucket by orbit.
version: 1
name: session-3-new
seed: 7
sensor: {profile: kinect, width: 640, height: 480, odometry_noise: false}
lighting: {ambient: 0.4, sun_intensity: 3.5, sun_azimuth_deg: 120, sun_elevation_deg: 70}
robot: {x: 0.5, y: -2.7, yaw_deg: 90.0, camera_pitch_deg: 0.0}
human: {x: 1.1, y: 0.3, gesture: point, target: bucket, hand: right, wrist_deviation_deg: [0.0, 5.0], elbow_flex_deg: 10.0}
objects:
  - {id: bucket, class: bucket, x: 0.3, y: -0.3, yaw_deg: 0}
  - {id: can, class: trash_can, x: 1.6, y: -1.0, yaw_deg: 200}
  - {id: ball, class: ball, x: -0.5, y: 0.4, color: [0.2, 0.4, 0.9]}
