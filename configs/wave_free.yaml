# A string free at z = 0 and force-driven at z = 1 (T = rho = 1): with u = 0 it is the
# free-free string, eigenfrequencies k pi (k = 0, 1, 2, ...; 0 is the rigid translation).
name: wave-free
plant:
  model: wave
  domain: [0.0, 1.0]
  parameters: {T: 1.0, rho: 1.0}
  boundary: {left: free, right: [force]}
  discretization: {method: fem, degree: 2}
  n_c: 60
design:
  lqr: {Q: 1.0, R: 1.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 20.0
  dt: 1.0e-3
  reference: [{time: 10.0, port: force, value: 1.0}]
  plant_n_c: 200
  deformation: {t_end: 10.0, step_time: 5.0}
