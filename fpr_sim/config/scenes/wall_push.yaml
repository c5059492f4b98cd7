# The wall of the wall_push task (fpr_control/config/mission_wall_push.yaml), for the probe of
# fpr_control/config/tool_probe.yaml (a 1 cm sphere 0.25 m ahead of the platform along x_p, 0.1 m below it): a
# vertical wall whose face is the plane x = 0.40, the solid beyond it. The mission believes the wall there too;
# a plant override of scene.offset moves this true one and not the mission's belief.
#   fpr-paper-sim --params params.yaml --params tool_probe.yaml --mission mission_wall_push.yaml --scene wall_push
# Keys: fpr_sim/fpr_sim/plant/scene.py and docs/interaction.md. World frame, metres.
scene:
  contact:
    stiffness: 5.0e+3          # k (N/m, exponent 1): 1 mm under 5 N
    damping: 5.0e+3            # c (N s/m^2): F_n = k d + c d d_dot, never pulling
    exponent: 1.0             # n
    friction: 0.3             # mu: 1.5 N of friction while sliding under 5 N
    friction_velocity: 1.0e-3 # eps of the regularised friction (m/s)
  planes:
    - {point: [0.40, 0.0, 0.0], normal: [-1.0, 0.0, 0.0]}   # the wall's face
