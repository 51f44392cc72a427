# Two strings coupled through their strains: L = [[1, 0.5], [0.5, 1]] in the strain
# block (general class, a full L). Fixed at z = 0, each driven by a force at z = 1.
# In the eigenvectors of the strain block they are two strings of tension 1/2 and 3/2,
# with eigenfrequencies (2j - 1) pi sqrt(lambda) / 2: 1.1107, 1.9238, 3.3322, ...
name: coupled-strings
plant:
  model: general
  domain: [0.0, 1.0]
  variables: [q1, q2, p1, p2]
  kinds: [strain, strain, momentum, momentum]
  P1: [[0, 0, 1, 0], [0, 0, 0, 1], [1, 0, 0, 0], [0, 1, 0, 0]]
  P0: [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]
  G0: [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0], [0, 0, 0, 0]]
  L: [[1, 0.5, 0, 0], [0.5, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
  boundary: {left: fixed, right: [q1, q2]}
  discretization: spectral
  n_c: 80
design:
  lqr: {Q: 1.0, R: 1.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 20.0
  dt: 1.0e-3
  reference: [{time: 10.0, port: q1, value: 1.0}]
  plant_n_c: 200
