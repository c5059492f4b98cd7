# A sample sweep for `fpr-sweep` (fpr_sim/fpr_sim/batch/sweep.py says what each key means).
# 2 controllers x 3 true worlds x 2 seeds on the short mission = 12 cases, about 20 s of CPU in all:
#   fpr-sweep fpr_sim/config/sweep_example.yaml --dry-run
#   fpr-sweep fpr_sim/config/sweep_example.yaml --out results/sweep_example
sweep:
  params: params.yaml              # beside this file, else a shipped config file
  missions: [mission_short.yaml]
  seeds: [0, 1]
  noise: true
  drag: true
  plant:                           # the true world, apart from what the controllers believe
    - label: nominal
    - label: heavier drones and an offset joint
      zip:
        drone.mass: [1.65, 1.65]
        drone.joint_offset: [[0.0, 0.0, 0.01], [0.0, 0.0, 0.05]]
  controller:
    - label: default               # params.yaml as shipped (feedback smoothing and observers on)
    - label: paper                 # the controller exactly as published
      set: paper_controller.yaml   # the keys of this partial parameter file
