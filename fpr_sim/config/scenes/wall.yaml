# A wall across the paper mission's path, for the probe of fpr_control/config/tool_probe.yaml (a 1 cm sphere
# 0.25 m ahead of the platform along x_p, 0.1 m below it): the first segment (x: 0 -> 0.5 m) asks the probe
# 1 cm into the wall, the second (y: 0 -> 0.5 m) slides it along, the yaw of the sixth pulls it away.
#   fpr-paper-sim --params params.yaml --params tool_probe.yaml --scene wall
# Keys: fpr_sim/fpr_sim/plant/scene.py and docs/interaction.md. World frame, metres.
scene:
  contact:
    stiffness: 5.0e+3          # k (N/m, exponent 1)
    damping: 5.0e+3            # c (N s/m^2): F_n = k d + c d d_dot, never pulling
    exponent: 1.0             # n
    friction: 0.3             # mu
    friction_velocity: 1.0e-3 # eps of the regularised friction (m/s)
  planes:
    - {point: [0.75, 0.0, 0.0], normal: [-1.0, 0.0, 0.0]}   # the wall's face, the solid beyond x = 0.75
