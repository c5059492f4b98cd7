# A fast mission (issue 26, docs/robustness.md "Online drag identification"): rest-to-rest 9th-degree motions as
# in mission_paper.yaml, but a 1 m climb in 1.1 s with a 0.5 m step forward (7.7 m/s^2 up at its peak, 53 N of
# feed-forward thrust on one drone), a 7.5 m dash along x in 3.1 s (7.3 m/s^2, 6 m/s: 6 N of drag per drone at
# the paper's A), a 4 m side step, a diagonal back and a 1 m descent in 1.1 s, with holds between; the legs stay
# inside the singularity-free workspace.
mission:
  start: {x: 0.0, y: 0.0, z: 0.0, phi_p: 0.0, theta_p: 0.0, psi_p: 0.0, q1: -0.7854, q2: -0.7854, q3: -0.7854}
  segments:
    - {to: {x: 0.5, z: 1.0}, duration: 1.1}
    - {to: {}, duration: 1.0}
    - {to: {x: 8.0}, duration: 3.1}
    - {to: {}, duration: 1.0}
    - {to: {y: 4.0}, duration: 2.2}
    - {to: {}, duration: 1.0}
    - {to: {x: 0.0, y: 0.0}, duration: 3.5}
    - {to: {}, duration: 1.0}
    - {to: {z: 0.0}, duration: 1.1}
    - {to: {}, duration: 2.0}
