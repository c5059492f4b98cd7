# The shipped controller in the true world of a real robot (docs/robustness.md, "The true world of a real
# robot"): the paper mission, noise and drag on, one world per block; 6 worlds x 3 seeds = 18 cases:
#   fpr-sweep fpr_sim/config/sweep_true_world.yaml --out results/true_world --workers 2
# The turbulence is MIL-HDBK-1797's low-altitude Dryden at 10 ft for a wind of 2 m/s there (W20):
# sigma_w = 0.1 W20 = 0.2 m/s, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4 = 0.39 m/s, the
# scale lengths of params.yaml.
sweep:
  params: params.yaml
  missions: [mission_paper.yaml]
  seeds: [0, 1, 2]
  noise: true
  drag: true
  plant:
    - label: nominal
    - label: latency 10 ms
      set: {sensing.latency_s: 0.01, sensing.drone_latency_s: 0.01}
    - label: platform and legs at 120 Hz
      set: {sensing.rate_hz: 120.0}
    - label: rotor lag 40 ms
      set: {actuator.time_constant: [0.04, 0.04, 0.04]}
    - label: wind 2 m/s and Dryden turbulence
      set: {wind.velocity: [2.0, 0.0, 0.0], wind.turbulence_intensity: [0.39, 0.39, 0.2]}
    - label: all together
      set: {sensing.latency_s: 0.01, sensing.drone_latency_s: 0.01, sensing.rate_hz: 120.0,
            actuator.time_constant: [0.04, 0.04, 0.04], wind.velocity: [2.0, 0.0, 0.0],
            wind.turbulence_intensity: [0.39, 0.39, 0.2]}
  controller:
    - label: default
