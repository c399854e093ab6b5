# Benchmark: the hand 4.4 m from the Kinect, near the end of its range (4.5 m): a hand about ten
# pixels wide and depth quantised to about 9 cm steps.
seed: 2405
robot: {x: -2.8, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -3.0}
human: {x: 2.2, y: 0.1, gesture: point, target: can, hand: right}
objects:
  - {id: can, class: trash_can, x: 1.2, y: -0.8}
  - {id: stool, class: stool, x: 1.0, y: 0.9}
  - {id: cone, class: traffic_cone, x: 3.3, y: -0.7}
