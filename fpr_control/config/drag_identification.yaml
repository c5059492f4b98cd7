# The passive controller with the online drag identification on (fpr_control/controllers/drag_identification.py,
# docs/robustness.md "Online drag identification"): each drone's drag learnt in flight with a memory of 1 s, from
# the believed control.drag_model (0: unknown) on. A partial ROS 2 parameter file, laid over a whole one:
#   fpr-paper-sim --params fpr_control/config/params.yaml --params fpr_control/config/drag_identification.yaml
# fpr-robustness --configurations drag-identification applies the same keys to its --params file.
/**:
  ros__parameters:
    control:
      drag_identification_memory_s: 1.0
