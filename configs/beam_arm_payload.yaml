# A flexible arm with a payload, driven at its root: the paper's beam pinned at z = 0,
# where a direct-drive motor (its inertia neglected) applies the torque (the output is
# the root's angular velocity), and a payload (mass 50 g, rotary inertia 2e-6 kg m^2)
# at the free tip z = 0.3. The torque drives the rotation at one end and the payload's
# inertia holds it at the other: that pair is integrated with continuous momenta and
# the payload's inertia joins the tip node; its mass is a state of the translation
# pair. Spectral and fem only. One rigid mode (the arm's rotation about the pin).
name: beam-arm-payload
plant:
  model: timoshenko
  domain: [0.0, 0.3]
  parameters: {T: 3.4531e5, rho: 0.0643, EI: 37.0116, I_rho: 2.1485e-6}
  boundary:
    left: {condition: pinned, ports: [torque]}
    right: {condition: free, body: {mass: 0.05, inertia: 2.0e-6}}
  discretization: spectral
  n_c: 80
design:
  lqr: {Q: 0.8, R: 10.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 1.5
  dt: 1.0e-4
  # a torque pulse: the arm turns to a new angle, and the controller brings it to rest
  reference: [{time: 0.1, port: torque, value: 0.05}, {time: 0.2, port: torque, value: 0.0}]
  plant_n_c: 200
  deformation: {t_end: 0.2, step_time: 0.1}
