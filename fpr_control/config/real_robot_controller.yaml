# The controllers for the real robot of fpr_sim/config/tolerance_real_robot.yaml: told the middle of its
# tolerances as their beliefs (latencies 5 ms of 0-10, rotors 30 ms of 20-40; fpr_control/controllers/
# delay_compensation.py) and learning the drag in flight (drag_identification.yaml). A partial ROS 2 parameter
# file, laid over a whole one; fpr-robustness --configurations real-robot applies its keys to its --params file.
/**:
  ros__parameters:
    control:
      believed_latency_s: 0.005
      believed_drone_latency_s: 0.005
      believed_rotor_time_constant_s: 0.03
      drag_identification_memory_s: 1.0
