# The wall_push task (issue 23, docs/interaction.md), for the probe of tool_probe.yaml (its front 0.26 m ahead of
# O_p): approach a vertical wall the controller believes at x = 0.40 (its normal [-1, 0, 0]), make contact, hold
# 5 N for 5 s, slide 20 cm along the wall (y) keeping 5 N, let go of the force, retract. fpr_sim's scene
# `wall_push` is the true wall.
#   fpr-paper-sim --params params.yaml --params tool_probe.yaml --mission mission_wall_push.yaml --scene wall_push
# A segment's `contact:` (fpr_control/fpr_control/controllers/contact_mission.py): the force (N) the tool pushes
# with along the world direction, ramped from the previous segment's; stiffness 0: the other axes hold the path.
mission:
  start: {x: 0.0, y: 0.0, z: 0.0, phi_p: 0.0, theta_p: 0.0, psi_p: 0.0, q1: -0.7854, q2: -0.7854, q3: -0.7854}
  segments:
    - {to: {x: 0.13}, duration: 4.0}     # approach: the probe 1 cm off the wall it believes in
    - {to: {}, duration: 1.0}            # at rest: the model error (no drag now) is learnt before contact
    - {to: {x: 0.14}, duration: 3.0,     # make contact: the push ramps from 0 to 5 N
       contact: {force: 5.0, direction: [1.0, 0.0, 0.0], stiffness: 0.0}}
    - {to: {}, duration: 5.0,            # hold 5 N for 5 s
       contact: {force: 5.0, direction: [1.0, 0.0, 0.0], stiffness: 0.0}}
    - {to: {y: 0.2}, duration: 4.0,      # slide 20 cm along the wall (5 cm/s on average) keeping 5 N
       contact: {force: 5.0, direction: [1.0, 0.0, 0.0], stiffness: 0.0}}
    - {to: {}, duration: 1.0,            # let go of the force: 5 N down to 0
       contact: {force: 0.0, direction: [1.0, 0.0, 0.0], stiffness: 0.0}}
    - {to: {x: 0.0}, duration: 3.0}      # retract
    - {to: {}, duration: 1.0}
