# A block with a chamfered hole under the start of the missions, for the peg of fpr_control/config/tool_peg.yaml
# (radius 1 cm, 10 cm long, its end face 15 cm below the platform): the hole's entry is 2 cm below that face,
# 2 mm of clearance around the peg; the floor under the block.
#   fpr-paper-sim --params params.yaml --params tool_peg.yaml --scene hole
# Keys: fpr_sim/fpr_sim/plant/scene.py and docs/interaction.md. World frame, metres.
scene:
  contact:
    stiffness: 2.0e+4          # k (N/m, exponent 1)
    damping: 2.0e+4            # c (N s/m^2)
    exponent: 1.0             # n
    friction: 0.2             # mu
    friction_velocity: 1.0e-3 # eps (m/s)
  planes:
    - {point: [0.0, 0.0, -0.27], normal: [0.0, 0.0, 1.0]}   # the floor the block stands on
  holes:
    - entry: [0.0, 0.0, -0.17]
      axis: [0.0, 0.0, 1.0]   # out of the block's face: the hole goes down
      radius: 0.012
      depth: 0.05
      chamfer: 0.002
      block_size: [0.2, 0.1]  # a 20 cm square face, 10 cm thick: its bottom on the floor
