# Two persons at face_to_face's table: alice across from the robot, bob at its side. Each looks at
# objects on a timeline of their own; both look at the toolbox from 3 s and at the cup from 16.5 s
# (joint attention).
name: two_people
description: alice and bob look at objects on independent timelines, sometimes at the same one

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
      seat: {position: [1.55, 0.00, 0.0], yaw_deg: 180}
      head_in_seat_m: [0.0, 0.0, 1.20]
      eyes_in_head_m: [0.085, 0.0, 0.02]
      cap_markers_in_head_m:  # each cap's distances in its own band (alice 27-50 mm, bob 60-100, carol 110-205): no two caps' within 8 mm
        C1: [0.023, -0.001, 0.113]
        C2: [-0.006, 0.039, 0.108]
        C3: [0.023, 0.026, 0.109]
        C4: [-0.013, -0.001, 0.114]
      posture:
        left_hand_m: [0.38, 0.18, 0.78]
        right_hand_m: [0.38, -0.18, 0.78]
      fov_deg: 120
      cone_deg: 30
    - name: bob
      seat: {position: [0.90, 0.95, 0.0], yaw_deg: -90}
      head_in_seat_m: [0.0, 0.0, 1.20]
      eyes_in_head_m: [0.085, 0.0, 0.02]
      cap_markers_in_head_m:
        C1: [-0.021, 0.056, 0.098]
        C2: [0.003, -0.035, 0.109]
        C3: [0.042, 0.010, 0.107]
        C4: [-0.057, 0.003, 0.100]
      posture:
        left_hand_m: [0.38, 0.18, 0.78]
        right_hand_m: [0.38, -0.18, 0.78]
      fov_deg: 120
      cone_deg: 30
  person_cameras:               # fixed cameras that keep the persons' faces in view (face_tracker)
    # on the robot's chest, below the neck, a longer lens than the head's (36 deg wide: her face ~85 px)
    - {name: torso, mount: base, position_m: [0.14, 0.0, 1.15], look_at_m: [1.80, 0.0, 1.15], width: 640, height: 480, fx: 1000.0, fy: 1000.0}
    # a webcam on the table's near corner facing bob's seat, between his view of the robot and of the
    # table (from the robot's head he is 30-70 deg turned; from here within about 30 deg)
    - {name: bob_cam, mount: world, position_m: [0.40, -0.45, 0.95], look_at_m: [0.90, 0.95, 1.20], width: 640, height: 480, fx: 1000.0, fy: 1000.0}
  objects:
    - name: toolbox
      id: 1
      shape: box
      size: [0.18, 0.32, 0.14]
      colour: [0.80, 0.12, 0.10]
      tags:
        - {family: tag36h11, id: 1, size_m: 0.08, face: "-x", offset_m: [0.0, 0.0]}
        - {family: tag36h11, id: 2, size_m: 0.08, face: "+z", offset_m: [0.0, 0.0]}
    - name: small_box
      id: 2
      shape: box
      size: [0.09, 0.09, 0.09]
      colour: [0.15, 0.35, 0.80]
      tags:
        - {family: tag36h11, id: 3, size_m: 0.06, face: "-x"}
    - name: cup
      id: 3
      shape: cylinder
      size: [0.09, 0.09, 0.11]
      colour: [0.95, 0.85, 0.20]
      tags:
        - {family: tag36h11, id: 4, size_m: 0.05, face: "-x"}

world:                          # what the world does: the simulator only
  seed: 1
  duration_s: 24.0
  robot: {pan_deg: 0.0, tilt_deg: 32.0}
  objects:
    toolbox: {position: [0.78, 0.30, 0.81], yaw_deg: 0}
    small_box: {position: [0.70, -0.02, 0.785], yaw_deg: 0}
    cup: {position: [0.80, -0.30, 0.795], yaw_deg: 0}
  person: alice                 # the robot follows alice (head_ctrl: the knowledge's first person)
  timeline:                     # person: whose gaze (default: alice)
    - {at_s: 2.0, look_at: toolbox, hold_s: 5.0, expect: toolbox}
    - {at_s: 9.0, look_at: small_box, hold_s: 5.0, expect: small_box}
    - {at_s: 16.0, look_at: cup, hold_s: 5.0, expect: cup}
    - {person: bob, at_s: 3.0, look_at: toolbox, hold_s: 3.5}
    - {person: bob, at_s: 10.0, look_at: cup, hold_s: 4.0}
    - {person: bob, at_s: 16.5, look_at: cup, hold_s: 4.0}
