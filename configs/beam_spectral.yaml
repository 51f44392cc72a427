# The paper's beam and design-1 weights on a design model that matches the PDE: one
# spectral (Legendre) element per variable, 20 polynomial degrees each (n_c = 80, as the
# paper's grid). Its G(s) is within 1e-6 of the PDE up to 1.1e5 rad/s, and the lowest
# closed-loop poles of the design loop agree with the PDE loop's to 1e-13 (phsdesign
# exact). The state is in energy coordinates (H = |x|^2 / 2), so Q_LQR = 0.8 I weights
# 1.6 H and R_c = alpha I is read in the same coordinates at every n_c; R_c: auto picks
# alpha (about 1.2e4 here).
name: beam-spectral
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary: {left: clamped, right: [force, torque]}
  discretization: spectral          # or staggered (the paper), {method: fem, degree: 2}
  n_c: 80
design:
  lqr: {Q: 0.8, R: 10.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 0.4
  dt: 1.0e-5
  initial: {tip_force: 10.0}
  reference: [{time: 0.2, port: force, value: 100.0}]
  plant_n_c: 200
