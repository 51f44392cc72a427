# A beam on a hub: the paper's beam pinned at z = 0 to a hub of rotary inertia
# 2e-4 kg m^2, which a motor turns (the input is the torque on the hub, the output its
# angular velocity); the tip at z = 0.3 is free. One rigid mode (the rotation of hub
# and beam together) sits at 0 rad/s.
name: beam-hub
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary:
    left: {condition: pinned, ports: [torque], body: {inertia: 2.0e-4}}
    right: free
  discretization: spectral
  n_c: 80
design:
  lqr: {Q: 0.8, R: 10.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 0.4
  dt: 1.0e-5
  reference: [{time: 0.2, port: torque, value: 1.0}]
  plant_n_c: 200
  deformation: {t_end: 0.2, step_time: 0.1}
