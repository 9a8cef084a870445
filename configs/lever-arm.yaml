# The default configuration with the lever arm estimated: the 21-state filter whose rear-axle block (the phone's
# forward and vertical offset from the rear axle, the axle's side-slip) the EKF estimates from the turns
# (docs/conventions.md "Lever arm"). Every other key as in configs/default.yaml.
pseudo:
  estimate_lever_arm: true
