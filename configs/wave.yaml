# The paper's Example 1 (spillover): the vibrating string with unit parameters, fixed at
# zeta = 0, Neumann (force) control and collocated velocity measurement at zeta = 1.
# The paper uses n_c = 59; the staggered grid needs an even n_c (2 variables), so 60.
# Weights: Q_LQR = I, R_LQR = 1 (a plain LQR). Assump:Rc holds for alpha below about 5.3
# at this size; R_c = 1 I keeps a wide margin.
name: wave
plant:
  model: wave
  domain: [0.0, 1.0]
  parameters: {T: 1.0, rho: 1.0}
  boundary: {left: fixed, right: [force]}
  n_c: 60
design:
  lqr: {Q: 1.0, R: 1.0}
  R_c: 1.0
verify: {n_c: 68}
simulate:
  t_end: 20.0
  dt: 1.0e-3
  initial: {tip_force: 1.0}
  reference: [{time: 10.0, port: force, value: 1.0}]
  plant_n_c: 200
  deformation: {t_end: 10.0, step_time: 5.0}
