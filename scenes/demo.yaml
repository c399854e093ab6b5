# pointcog demo scene: a person points at a trash can in front of the Turtlebot.
# Every field is shown; those marked (optional) may be left out.
version: 1                 # scene schema version (optional)
name: demo                 # (optional) defaults to the file name
seed: 7                    # every random choice (body, clothes, object shapes, noise) flows from it

sensor:                    # (optional)
  profile: kinect          # clean | kinect | kinect-8bit
  width: 640
  height: 480
  odometry_noise: false    # add wheel-odometry noise to the frame's T_world_camera

lighting:                  # (optional)
  ambient: 0.35            # 0-2
  sun_intensity: 3.0       # directional light, 0-20
  sun_azimuth_deg: 30
  sun_elevation_deg: 60    # 5-90

room:                      # (optional) centred on the origin, walls 2.6 m high
  size: [10.0, 10.0]
  floor_color: [0.55, 0.5, 0.45]
  wall_color: [0.85, 0.84, 0.8]

robot:                     # Turtlebot 2 base pose on the floor
  x: 0.0
  y: 0.0
  yaw_deg: 0.0             # 0 = facing +x
  camera_pitch_deg: -5.0   # positive tilts the Kinect down (optional)

human:
  x: 3.0                   # midpoint between the feet
  y: 0.35
  gesture: point           # point | point-thumb-out | open-palm | fist | thumbs-up | ok | wave | relaxed
  target: can              # id of the object pointed at (required for pointing gestures)
  hand: right              # (optional) right | left, else from the seed
  wrist_deviation_deg: [0.0, 8.0]   # (optional) wrist flexion and radial/ulnar deviation
  elbow_flex_deg: 10.0     # (optional)
  # yaw_deg: 180           # (optional) facing direction; default: towards the target
  # height: 1.75           # (optional) 1.4-2.1 m; build, skin_color, shirt_color, trousers_color likewise

objects:                   # floor objects; class from sim.objects.CLASSES or pybullet:<urdf>
  - {id: can, class: trash_can, x: 2.1, y: -0.6, yaw_deg: 0}
  - {id: chair, class: chair, x: 3.4, y: -1.2, yaw_deg: 120}
  - {id: ball, class: ball, x: 1.9, y: 0.55, color: [0.9, 0.2, 0.15]}
  - {id: cone, class: traffic_cone, x: 3.7, y: 1.3}
