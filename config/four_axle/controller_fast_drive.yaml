# The per-axle controller for a fast drive (torque lag tau = 0.05 s; the wet_patch_fast_drive
# scenario): controller.yaml with the drive-matched tau_0 = 0.033 s of ../fast_drive/ (docs/adhesion_loss.md).
/**:
  ros__parameters:
    base_params_file: four_axle/controller.yaml
    gains: {tau0_s: 0.033}
    limits: {drive_lag_s: 0.05}  # the braking safety plans with this drive's lag
