# A sample gain search for `fpr-tune` (fpr_sim/fpr_sim/batch/tune.py says what each key means).
# 16 trials x (1 mission x 2 true worlds x 2 seeds) = 64 runs of the short mission, about 2 min of CPU:
#   fpr-tune fpr_sim/config/tune_example.yaml --out results/tune_example
#   fpr-paper-sim --params results/tune_example/best_params.yaml
tune:
  params: params.yaml
  missions: [mission_short.yaml]
  seeds: [0, 1]
  plant:                           # tune for the worst of these true worlds
    - label: nominal
    - label: heavier drones, 1 cm joint offset
      set: {drone.mass: 1.65, drone.joint_offset: [0.0, 0.0, 0.01]}
  trials: 16                       # the first trial is params.yaml itself
  search_seed: 0
  space:
    control.kp: {loguniform: [1.0, 20.0]}
    control.kd: {loguniform: [1.0, 20.0]}
    control.smc_lambda: {loguniform: [5.0, 50.0]}
    control.smc_ks: {loguniform: [2.0, 50.0]}
    control.smc_eps: {loguniform: [0.2, 5.0]}
    control.observer_gain: {uniform: [0.0, 30.0]}
    control.attitude_observer_gain: {uniform: [0.0, 100.0]}
