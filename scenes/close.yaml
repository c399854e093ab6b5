# Close band (hand 0.5-1 m from the Kinect): the person stands right in front of the robot.
seed: 101
robot: {x: 0.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -22.0}
human: {x: 1.0, y: 0.1, gesture: point, target: box, hand: right, yaw_deg: 200}
objects:
  - {id: box, class: box, x: 0.9, y: -1.0}
  - {id: bucket, class: bucket, x: 2.2, y: -0.6}
