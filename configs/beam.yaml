# The paper's design 1 (Section 4.2): Q_LQR = 0.8 I, R_LQR = 10 I, R_c = 10 I, n_c = 80.
name: beam-design1
plant:
  model: timoshenko
  domain: [0.0, 0.3]                # metres
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary: {left: clamped, right: [force, torque]}   # actuated ports
  n_c: 80                           # state dimension of the design model (20 elements x 4 variables)
design:
  lqr: {Q: 0.8, R: 10.0}            # scalars mean multiples of identity; N (cross term) optional
  R_c: 10.0                         # alpha in R_c = alpha*I
verify: {n_c: 200}
