# The paper's Fig. 4: the person's own hand partly covers the laptop she looks at (the right hand
# by the posture, the left one by a movement); enough of it stays visible: the laptop stays the
# attentional object.
name: hand_occlusion
description: the person's hands partly cover the laptop, which stays the attentional object

knowledge:                      # what the robot knows: modules read only this part
  environment:
    obstacles:
      - {name: table, shape: box, size: [0.80, 1.20, 0.04], position: [0.75, 0.0, 0.72], colour: [0.55, 0.40, 0.25]}
      - {name: floor, shape: box, size: [4.0, 4.0, 0.02], position: [0.6, 0.0, -0.01], colour: [0.35, 0.35, 0.38]}
  robot:
    name: hrp2
    base: {position: [-0.25, 0.0, 0.0], yaw_deg: 0}
    body: {height_m: 1.57, width_m: 0.613, depth_m: 0.35}
    neck:
      pan_axis_m: [0.0, 0.0, 1.36]      # pan joint in the base frame
      tilt_offset_m: [0.0, 0.0, 0.05]   # tilt joint from the pan joint
      pan_limits_deg: [-45, 45]
      tilt_limits_deg: [-30, 45]        # positive: looking down
      max_velocity_rad_s: 2.0
      max_acceleration_rad_s2: 8.0
    cameras:                            # a stereo pair looking along the head's X axis
      width: 640
      height: 480
      fx: 500.0
      fy: 500.0
      baseline_m: 0.12
      position_in_head_m: [0.08, 0.0, 0.06]
  persons:
    - name: alice
      seat: {position: [1.55, 0.0, 0.0], yaw_deg: 180}
      head_in_seat_m: [0.0, 0.0, 1.20]
      eyes_in_head_m: [0.085, 0.0, 0.02]
      cap_markers_in_head_m:            # no two inter-marker distances within 8 mm: unlabelled markers identify
        C1: [0.087, 0.013, 0.094]
        C2: [-0.011, 0.040, 0.110]
        C3: [-0.046, -0.082, 0.092]
        C4: [-0.090, -0.009, 0.093]
        C5: [0.037, 0.043, 0.105]
      posture:                          # seat frame: the left hand rests, the right one is raised
        left_hand_m: [0.38, 0.18, 0.78]
        right_hand_m: [0.30, -0.05, 1.00]  # raised: it covers part of the laptop
      fov_deg: 120
      cone_deg: 30
      wrist_markers: [left, right]      # one marker on each wrist: GEO follows the hands
  person_cameras:               # fixed cameras that keep the persons' faces in view (face_tracker): the head's never lose hers here, this one sees her face larger
    # on the robot's chest, below the neck, a longer lens than the head's (36 deg wide: her face ~85 px)
    - {name: torso, mount: base, position_m: [0.14, 0.0, 1.15], look_at_m: [1.80, 0.0, 1.15], width: 640, height: 480, fx: 1000.0, fy: 1000.0}
  objects:
    - name: laptop
      id: 1
      shape: compound
      parts:                            # centred on the bounding box: base, then the screen
        - {shape: box, size: [0.24, 0.34, 0.02], offset: [0.0249, 0.0, -0.1186]}
        - {shape: box, size: [0.012, 0.34, 0.24], offset: [-0.1141, 0.0, 0.01], pitch_deg: -12}
      colour: [0.25, 0.25, 0.28]
      tags:                             # on the back of the screen, facing the robot
        - {family: tag36h11, id: 10, size_m: 0.08, face: "-x", part: 1, offset_m: [0.0, 0.03]}
    - name: bottle
      id: 2
      shape: cylinder
      size: [0.07, 0.07, 0.17]
      colour: [0.10, 0.55, 0.25]
      tags:
        - {family: tag36h11, id: 11, size_m: 0.05, face: "-x", offset_m: [0.0, 0.02]}
    - name: white_box
      id: 3
      shape: box
      size: [0.10, 0.10, 0.09]
      colour: [0.95, 0.95, 0.95]
      tags:
        - {family: tag36h11, id: 12, size_m: 0.06, face: "-x"}
    - name: cup
      id: 4
      shape: cylinder
      size: [0.08, 0.08, 0.10]
      colour: [0.95, 0.85, 0.20]
      tags:
        - {family: tag36h11, id: 13, size_m: 0.05, face: "-x"}

world:                          # what the world does: the simulator only
  seed: 7
  duration_s: 16.0
  robot: {pan_deg: 0.0, tilt_deg: 32.0}
  objects:
    laptop: {position: [0.82, 0.0, 0.8686], yaw_deg: 0}
    bottle: {position: [0.56, 0.11, 0.825], yaw_deg: 0}
    white_box: {position: [0.56, -0.11, 0.785], yaw_deg: 0}
    cup: {position: [0.85, 0.40, 0.79], yaw_deg: 0}
  person: alice
  timeline:
    - {at_s: 1.5, look_at: laptop, hold_s: 13.0, expect: laptop}
    - {at_s: 5.0, hand: left, to: [0.36, 0.09, 0.97], duration_s: 0.8}   # in front of the laptop too
    - {at_s: 9.0, hand: left, to: [0.38, 0.18, 0.78], duration_s: 0.8}   # back to rest
