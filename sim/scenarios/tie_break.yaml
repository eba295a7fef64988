# Truth scenario: a tie broken by the line of sight. Two small boxes about 6 degrees apart as the
# person sees them, both fully visible, both in the attentional cone; the gaze rests 1 degree off
# box_a (toward box_b), then 1 degree off box_b (toward box_a). The paper's rule (the candidate
# closest to the line of sight) gives box_a, then box_b.
name: tie_break
description: two small boxes 6 deg apart; the gaze 1 deg off each in turn picks each in turn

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
      posture:                          # hands resting on the table edge, seat frame
        left_hand_m: [0.38, 0.18, 0.78]
        right_hand_m: [0.38, -0.18, 0.78]
      fov_deg: 120
      cone_deg: 30
  person_cameras:               # fixed cameras that keep the persons' faces in view (face_tracker)
    # on the robot's chest, below the neck, a longer lens than the head's (36 deg wide: her face ~85 px)
    - {name: torso, mount: base, position_m: [0.14, 0.0, 1.15], look_at_m: [1.80, 0.0, 1.15], width: 640, height: 480, fx: 1000.0, fy: 1000.0}
  objects:
    - name: box_a
      id: 1
      shape: box
      size: [0.06, 0.06, 0.08]
      colour: [0.85, 0.20, 0.15]
      tags:
        - {family: tag36h11, id: 21, size_m: 0.045, face: "-x"}
    - name: box_b
      id: 2
      shape: box
      size: [0.06, 0.06, 0.08]
      colour: [0.15, 0.35, 0.85]
      tags:
        - {family: tag36h11, id: 22, size_m: 0.045, face: "-x"}

world:
  seed: 11
  duration_s: 15.0
  robot: {pan_deg: 0.0, tilt_deg: 32.0}
  objects:
    box_a: {position: [0.78, 0.041, 0.781], yaw_deg: 0}
    box_b: {position: [0.78, -0.041, 0.781], yaw_deg: 0}
  person: alice
  timeline:                     # offset_deg: [yaw left, pitch down]; the person faces -x, so +yaw is toward -y
    - {at_s: 2.0, look_at: box_a, offset_deg: [1.0, 0.0], hold_s: 4.0, expect: box_a}
    - {at_s: 6.0, look_at: box_b, offset_deg: [-1.0, 0.0], hold_s: 4.0, expect: box_b}   # straight from box_a
