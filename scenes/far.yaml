# Far band (hand 1.7-4.5 m from the Kinect): the hand is a dozen pixels wide.
seed: 303
robot: {x: -1.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -2.0}
human: {x: 3.2, y: -0.3, gesture: point, target: pipe, wrist_deviation_deg: [10.0, -12.0]}
objects:
  - {id: pipe, class: pipe, x: 2.0, y: 0.6, yaw_deg: 70}
  - {id: lamp, class: lamp, x: 3.6, y: 1.2}
  - {id: office_chair, class: office_chair, x: 1.6, y: -1.0, yaw_deg: 200}
