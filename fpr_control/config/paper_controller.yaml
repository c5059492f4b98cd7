# The controller of the paper as published (section IV): the suite's three additions off and no drag model.
# A partial ROS 2 parameter file, laid over a whole one (its keys replace those of the file before it):
#   fpr-paper-sim --params fpr_control/config/params.yaml --params fpr_control/config/paper_controller.yaml
# fpr-robustness --configurations paper applies the same keys to its --params file.
/**:
  ros__parameters:
    control:
      feedback_smoothing_s: 0.0   # no low-pass on the feedback part of t_i^d
      observer_gain: 0.0          # no passive disturbance observer
      attitude_observer_gain: 0.0 # no attitude disturbance observer
      drag_model: [0.0, 0.0, 0.0] # the drag unknown to the controller
