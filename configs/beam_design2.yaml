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
