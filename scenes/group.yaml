# pointcog group scene: the person points at a ball while two bystanders stand in view, one of them
# waving to someone else. Bystanders never point; each draws its body, looks and pose from its own seed.
version: 1
name: group
seed: 31

lighting: {ambient: 0.35, sun_intensity: 3.0, sun_azimuth_deg: 30, sun_elevation_deg: 60, shadows: true}

room:
  size: [10.0, 10.0]
  floor_texture: wood
  wall_texture: paint

robot: {x: 0.0, y: 0.0, yaw_deg: 0.0, camera_pitch_deg: -5.0}

human: {x: 2.8, y: 0.3, gesture: point, target: ball, hand: right}

bystanders:                # (optional) up to 6 other people; fields as human's, less target; gesture not pointing
  - {x: 3.9, y: 1.6, gesture: wave, yaw_deg: -160}   # yaw_deg (optional): default faces the robot
  - {x: 4.3, y: -1.7, gesture: relaxed}

objects:
  - {id: ball, class: ball, x: 1.9, y: -0.5, color: [0.9, 0.2, 0.15]}
  - {id: chair, class: chair, x: 3.3, y: -0.6, yaw_deg: 120}
