# An Euler-Bernoulli cantilever with the paper's beam data (rho = 0.0643 kg/m,
# EI = 37.0116 N m^2, length 0.3 m): clamped at z = 0, force and torque at z = 0.3.
# Its eigenfrequencies solve 1 + cos(bl) cosh(bl) = 0, with w = (bl)^2 sqrt(EI/rho)/l^2:
# 937.3, 5873.9, 16447 rad/s, ...; the Timoshenko beam's first is 933.9 (shear and
# rotary inertia soften it). The staggered grid does not apply (a second-order
# operator): the default is the spectral element.
name: euler-bernoulli
plant:
  model: euler_bernoulli
  domain: [0.0, 0.3]
  parameters: {rho: 0.0643, EI: 37.0116}
  boundary: {left: clamped, right: [force, torque]}
  discretization: spectral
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
  deformation: {t_end: 0.2, step_time: 0.1}
