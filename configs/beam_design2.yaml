# The paper's design 2 (Section 4.2): Q_LQR = 0.8 I, R_LQR = 1.33 I, R_c = 4 I, n_c = 80.
name: beam-design2
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary: {left: clamped, right: [force, torque]}
  n_c: 80
design:
  lqr: {Q: 0.8, R: 1.33}
  R_c: 4.0
verify: {n_c: 200}
