# A flexible arm with a tip body: the paper's beam clamped at z = 0, with a rigid body
# (mass 50 g, rotary inertia 2e-6 kg m^2) at z = 0.3 that carries the actuators. The
# body's momenta are states of the plant; the inputs are the force and torque on the
# body, the outputs its velocity and angular velocity. The body lowers the first mode
# from 933.9 to 273.9 rad/s.
name: beam-tip-body
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary:
    left: clamped
    right: {ports: [force, torque], body: {mass: 0.05, inertia: 2.0e-6}}
  discretization: spectral          # fem works too, with a consistent mass or more elements
  n_c: 80
design:
  lqr: {Q: 0.8, R: 10.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 0.4
  dt: 1.0e-5
  initial: {tip_force: 10.0}        # static equilibrium under a 10 N force on the body
  reference: [{time: 0.2, port: force, value: 100.0}]
  plant_n_c: 200
  deformation: {t_end: 0.2, step_time: 0.1}
