# A peg under the platform: a cylinder of radius 1 cm and 10 cm pointing down, its end face 15 cm below O_p,
# 100 g. A partial parameter file laid over the shared one: --params params.yaml --params tool_peg.yaml
# (fpr_sim/config/scenes/hole.yaml holds the hole it fits). Keys: docs/parameters.md.
/**:
  ros__parameters:
    tool:
      geometry: peg
      tip_position: [0.0, 0.0, -0.15]
      tip_orientation: [3.141592653589793, 0.0, 0.0]    # z_t = -z_p: the peg points down
      radius: 0.01
      length: 0.1
      mass: 0.1
      center_of_mass: [0.0, 0.0, -0.1]
      inertia: [9.0e-5, 9.0e-5, 5.0e-6]
