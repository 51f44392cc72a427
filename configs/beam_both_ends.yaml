# The paper's beam, free at both ends and actuated at both: a force and a torque at
# z = 0 and at z = 0.3 (4 inputs: left.force, left.torque, right.force, right.torque;
# outputs the velocities of the ends). The plant has two rigid-body modes at 0 rad/s
# (translation and rotation), which the state feedback stabilizes.
name: beam-both-ends
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary: {left: [force, torque], right: [force, torque]}
  discretization: spectral
  n_c: 80
design:
  lqr: {Q: 0.8, R: 10.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 0.4
  dt: 1.0e-5
  reference: [{time: 0.2, port: right.force, value: 100.0}]
  plant_n_c: 200
  deformation: {t_end: 0.2, step_time: 0.1}
