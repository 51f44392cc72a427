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
simulate:                           # the paper's Section 4.3 scenario
  t_end: 0.4
  dt: 1.0e-5
  initial: {tip_force: 10.0}        # static equilibrium under a 10 N tip force; observer at 0
  reference: [{time: 0.2, port: force, value: 100.0}]
  plant_n_c: 200
  extra_initial:                    # further initial conditions (figures ErrorNorm, EstimatedEnergies)
    - {tip_force: 5.0}
    - {tip_force: -10.0}
    - {tip_force: 20.0}
  deformation: {t_end: 0.2, step_time: 0.1}
