# Scenarios of the controller comparison (`compare`): parameter overrides, applied to every
# node that declares them. All but period_2ms change the plant only: the controller is not
# told (a different control period changes the DSP itself).
nominal: {}
payload_50pct_link2:        # a tip mass adding 50 % to p2: m L2^2 = 0.5 p2 -> m = 1.014 kg
  payload_mass: 1.014
friction_x2:
  friction_scale: 2.0
tip_force_step:             # 10 N pushing the tip along +y from t = 1 s (mid-cruise)
  tip_disturbance_force: [0.0, 10.0]
  tip_disturbance_profile: step
  tip_disturbance_start: 1.0
tip_force_sinusoid:         # 5 N at 5 Hz on both axes from t = 0.5 s
  tip_disturbance_force: [5.0, 5.0]
  tip_disturbance_profile: sinusoid
  tip_disturbance_start: 0.5
  tip_disturbance_frequency: 5.0
encoder_4096:
  encoder_counts_per_revolution: 4096
period_2ms:
  period: 0.002
delay_2_samples:
  measurement_delay_samples: 2
