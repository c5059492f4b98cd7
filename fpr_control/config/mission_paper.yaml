# The default mission, in the spirit of the paper's Fig. 6: successive rest-to-rest 9th-degree
# motions of x, y, z, roll, pitch and yaw of the platform and of the three leg angles, inside the
# singularity-free workspace q_i in (-pi/2, 0). A waypoint given as a mapping changes only the named
# coordinates of the previous waypoint. Units: m and rad; durations in s.
mission:
  start: {x: 0.0, y: 0.0, z: 0.0, phi_p: 0.0, theta_p: 0.0, psi_p: 0.0, q1: -0.7854, q2: -0.7854, q3: -0.7854}
  segments:
    - {to: {x: 0.5}, duration: 4.0}
    - {to: {y: 0.5}, duration: 4.0}
    - {to: {z: 0.5}, duration: 4.0}
    - {to: {phi_p: 0.2}, duration: 4.0}
    - {to: {theta_p: 0.2}, duration: 4.0}
    - {to: {psi_p: 0.4}, duration: 4.0}
    - {to: {q1: -1.1}, duration: 4.0}
    - {to: {q2: -0.5}, duration: 4.0}
    - {to: {q3: -1.1}, duration: 4.0}
    - {to: {x: 0.0, y: 0.0, z: 0.0, phi_p: 0.0, theta_p: 0.0, psi_p: 0.0, q1: -0.7854, q2: -0.7854, q3: -0.7854},
       duration: 6.0}
    - {to: {}, duration: 2.0}
