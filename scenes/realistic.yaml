# The demo scene with every realistic-look feature on (see demo.yaml for each field): a wooden
# floor, wallpaper, mottled object materials, the sun's shadows, a warm ceiling lamp, window light
# and the Kinect v1 colour camera's look. `pointcog bench --only render --scene scenes/realistic.yaml`
# times it against stock pyrender.
version: 1
name: realistic
seed: 7

sensor:
  profile: kinect-look     # blur 0.7 px, vignette 0.25, white balance (1.06, 1, 0.9), noise 3 levels
  width: 640
  height: 480

lighting:
  ambient: 0.3
  sun_intensity: 3.0
  sun_azimuth_deg: 150
  sun_elevation_deg: 45
  shadows: true
  sun_kelvin: 5500
  window_intensity: 0.8
  window_azimuth_deg: 100
  window_kelvin: 7500
  lamps:
    - {x: 2.5, y: -0.5, intensity: 1.0, kelvin: 2900, cone_deg: 60}

room:
  size: [10.0, 10.0]
  floor_color: [0.55, 0.42, 0.3]
  wall_color: [0.85, 0.84, 0.8]
  floor_texture: wood
  wall_texture: wallpaper
  object_variation: 0.15

robot:
  x: 0.0
  y: 0.0
  yaw_deg: 0.0
  camera_pitch_deg: -5.0

human:
  x: 3.0
  y: 0.35
  gesture: point
  target: can
  hand: right
  wrist_deviation_deg: [0.0, 8.0]
  elbow_flex_deg: 10.0

objects:
  - {id: can, class: trash_can, x: 2.1, y: -0.6, yaw_deg: 0}
  - {id: chair, class: chair, x: 3.4, y: -1.2, yaw_deg: 120}
  - {id: ball, class: ball, x: 1.9, y: 0.55, color: [0.9, 0.2, 0.15]}
  - {id: cone, class: traffic_cone, x: 3.7, y: 1.3}
