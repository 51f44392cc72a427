# Sweep of the paper's beam: the SPR gain alpha (R_c = alpha I) against the LQR input
# weight R_LQR, each point verified on the refined plant n = 200. `make sweep` runs it.
name: beam_rc
config: ../beam.yaml
grid:
  design.R_c: [0.5, 1, 2, 4, 8, 16]
  design.lqr.R: [1, 3, 10]
verify_nc: 200
