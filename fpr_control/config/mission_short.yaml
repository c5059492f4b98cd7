# A short mission for tests and quick checks: one translation, one rotation, one leg motion.
mission:
  start: {x: 0.0, y: 0.0, z: 0.0, phi_p: 0.0, theta_p: 0.0, psi_p: 0.0, q1: -0.7854, q2: -0.7854, q3: -0.7854}
  segments:
    - {to: {x: 0.3, z: 0.2}, duration: 2.0}
    - {to: {phi_p: 0.1, psi_p: 0.2}, duration: 2.0}
    - {to: {q1: -1.0}, duration: 2.0}
