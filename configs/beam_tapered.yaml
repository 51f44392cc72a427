# A tapered cantilever: the paper's beam whose cross-section shrinks linearly to half
# its width at the tip (a rectangle of constant height: T, rho, EI, I_rho all scale
# with the width 1 - z / 0.6). Coefficients that vary along z: the design models
# integrate them by quadrature, exact by the fourth-order Magnus method.
name: beam-tapered
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters:
    T: "3.4531e5*(1 - z/0.6)"
    rho: "0.0643*(1 - z/0.6)"
    EI: "37.0116*(1 - z/0.6)"
    I_rho: "2.1485e-6*(1 - z/0.6)"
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
