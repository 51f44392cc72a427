# A single-link flexible arm as an Euler-Bernoulli beam (the paper's beam data, no shear
# or rotary inertia of the section): pinned at its hub z = 0, where a direct-drive motor
# (its inertia neglected) applies the torque (the output is the hub's angular velocity),
# and a payload (mass 50 g, rotary inertia 2e-6 kg m^2) at the free tip z = 0.3. The
# torque makes the beam's ports force-and-torque kind, so the payload is merged into the
# tip's value and slope functions (its m v^2 / 2 and J w^2 / 2 in the co-energy mass, no
# state of its own). Frequencies: 0 (the rotation about the pin), 2691.9, 10085, 20841
# rad/s. The staggered grid does not apply: spectral or fem.
name: eb-arm-payload
plant:
  model: euler_bernoulli
  domain: [0.0, 0.3]
  parameters: {rho: 0.0643, EI: 37.0116}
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
