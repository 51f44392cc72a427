# The paper's beam made of two materials: from z = 0.15 on, the beam is twice as stiff
# and half as heavy (T, EI doubled, rho and I_rho halved). A piecewise coefficient puts
# an element boundary on the interface (the spectral method: one element per segment),
# so the interface costs the discretization no order; exact integrates segment by
# segment.
name: beam-two-materials
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters:
    T: {piecewise: {breaks: [0.15], values: [3.4531e5, 6.9062e5]}}
    rho: {piecewise: {breaks: [0.15], values: [0.0643, 0.03215]}}
    EI: {piecewise: {breaks: [0.15], values: [37.0116, 74.0232]}}
    I_rho: {piecewise: {breaks: [0.15], values: [2.1485e-6, 1.07425e-6]}}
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
