# Controllers that cope (docs/robustness.md, "Controllers that cope"): the worlds of sweep_true_world.yaml, flown
# by the shipped controller and by one told the delays and the rotor lag of the combined world (its beliefs,
# control.believed_*; never the world's keys); 6 worlds x 2 controllers x 3 seeds = 36 cases:
#   fpr-sweep fpr_sim/config/sweep_true_world_cope.yaml --out results/true_world_cope --workers 2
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
    - label: believing 10 ms and 40 ms
      set: {control.believed_latency_s: 0.01, control.believed_drone_latency_s: 0.01,
            control.believed_rotor_time_constant_s: 0.04}
