# Mid band (hand 1-1.7 m from the Kinect).
seed: 202
robot: {x: 0.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -12.0}
human: {x: 1.45, y: 0.25, gesture: point-thumb-out, target: bottle, hand: left}
objects:
  - {id: bottle, class: bottle, x: 1.5, y: -0.5}
  - {id: stool, class: stool, x: 2.6, y: -0.9}
  - {id: demijohn, class: demijohn, x: 2.9, y: 1.0}
