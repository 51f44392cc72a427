# A transmission line (telegrapher's equations), per unit length L' = C' = 1, series
# resistance R' = 0.05 and shunt conductance G' = 0.02, length 1. Energy variables:
# the charge q (co-energy the voltage V = q / C') and the flux phi (co-energy the
# current I = phi / L'):  dq/dt = -dI/dz - G' V,  dphi/dt = -dV/dz - R' I.
# Shorted at z = 0 (V = 0) and voltage-driven at z = 1 (input V(1), output the current
# into the line). The other terminations and causalities:
#   --set 'plant.boundary.right=[phi]' --set 'simulate.reference=[{time: 20.0, port: phi, value: 1.0}]'
#                                                current-driven (input the current, output V)
#   --set 'plant.boundary.left={zero: [phi]}'    open at z = 0 (I = 0)
name: transmission-line
plant:
  model: general
  domain: [0.0, 1.0]
  variables: [q, phi]
  kinds: [strain, momentum]
  P1: [[0, -1], [-1, 0]]
  P0: [[0, 0], [0, 0]]
  G0: [[0.02, 0], [0, 0.05]]
  L: [1.0, 1.0]
  boundary: {left: {zero: [q]}, right: [q]}
  discretization: {method: fem, degree: 2}
  n_c: 40
design:
  lqr: {Q: 1.0, R: 1.0}
  R_c: auto
verify: {n_c: 200}
simulate:
  t_end: 40.0
  dt: 1.0e-3
  reference: [{time: 20.0, port: q, value: 1.0}]
  plant_n_c: 200
