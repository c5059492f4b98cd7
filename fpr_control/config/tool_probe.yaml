# A probe on the platform: a 1 cm sphere 0.25 m ahead of the platform along x_p and 0.1 m below it, 50 g.
# A partial parameter file laid over the shared one: --params params.yaml --params tool_probe.yaml
# (fpr_sim/config/scenes/wall.yaml is the wall it meets). Keys: docs/parameters.md.
/**:
  ros__parameters:
    tool:
      geometry: sphere
      tip_position: [0.25, 0.0, -0.1]
      tip_orientation: [0.0, 1.5707963267948966, 0.0]   # z_t along x_p: the probe points ahead
      radius: 0.01
      length: 0.0
      mass: 0.05
      center_of_mass: [0.15, 0.0, -0.06]
      inertia: [1.0e-5, 2.0e-4, 2.0e-4]
