# pointcog demo scene: a person points at a trash can in front of the Turtlebot.
# Every field is shown; those marked (optional) may be left out.
version: 1                 # scene schema version (optional)
name: demo                 # (optional) defaults to the file name
seed: 7                    # every random choice (body, clothes, object shapes, noise) flows from it

sensor:                    # (optional)
  profile: kinect          # clean | kinect | kinect-8bit | kinect-look (the colour camera's own look)
  width: 640
  height: 480
  odometry_noise: false    # add wheel-odometry noise to the frame's T_world_camera
  # The colour camera's look, each (optional) replacing the profile's (kinect: all off):
  # white_balance: [1.06, 1.0, 0.9]   # per-channel gains in linear light, 0.25-4
  # exposure_ev: 0.0       # stops, -3..3
  # blur_sigma: 0.7        # Gaussian blur in px, 0-3
  # vignette: 0.25         # light lost in the corners, 0-0.9
  # rgb_noise_sigma: 3.0   # sensor noise in 8-bit levels, 0-20

lighting:                  # (optional)
  ambient: 0.35            # 0-2
  sun_intensity: 3.0       # directional light, 0-20
  sun_azimuth_deg: 30
  sun_elevation_deg: 60    # 5-90
  # Off unless set (scenes/realistic.yaml sets them all):
  # shadows: true          # the sun casts the person's and the objects' shadows
  # sun_kelvin: 5500       # the sun's colour temperature, 1500-12000 (default: white)
  # window_intensity: 0.8  # a window's light (irradiance at the room centre, 0-20; 0 = none)
  # window_azimuth_deg: 100  # the wall it is on, seen from the room centre
  # window_kelvin: 7500
  # lamps:                 # up to 3 ceiling lamps; intensity = irradiance on the floor below (0-20)
  #   - {x: 2.5, y: -0.5, intensity: 1.0, kelvin: 2900, cone_deg: 60, drop: 0.1}  # cone_deg: a spot (5-85), else a bare bulb; drop: m below the ceiling

room:                      # (optional) centred on the origin, walls 2.6 m high
  size: [10.0, 10.0]
  floor_color: [0.55, 0.5, 0.45]
  wall_color: [0.85, 0.84, 0.8]
  # floor_texture: wood    # (optional) wood | carpet | tiles | concrete, around floor_color; default flat
  # wall_texture: paint    # (optional) paint | wallpaper | panels, around wall_color
  # object_variation: 0.15 # (optional) 0-0.5: mottles the objects' materials (solid noise)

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
  # body: anny             # (optional) anny (default): the skinned Anny body (assets/bodies), its shape, skin
  #                        # tone, hair and clothes from the seed; height, build, skin_color, shirt_color,
  #                        # trousers_color override them | mannequin: the rigid person of the first models

objects:                   # floor objects; class from sim.world.objects.CLASSES or pybullet:<urdf>
  - {id: can, class: trash_can, x: 2.1, y: -0.6, yaw_deg: 0}
  - {id: chair, class: chair, x: 3.4, y: -1.2, yaw_deg: 120}
  - {id: ball, class: ball, x: 1.9, y: 0.55, color: [0.9, 0.2, 0.15]}
  - {id: cone, class: traffic_cone, x: 3.7, y: 1.3}
