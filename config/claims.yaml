# The bounds by which `report` judges the paper's claims on a run (scara_smc.sim.claims).
# The paper states its claims in words (Sec. IV and V); these are the package's reading of
# them, written down once so that a verdict can be checked and argued with.
smooth_control:
  # "The resulting control signals are smooth, unlike the conventional sliding mode
  # controllers": the run's smoothed torque variation (both joints) against a simulation of
  # the sign-function law (sign_smc) on the same manifold with the run's parameters
  max_variation_ratio: 0.5
tracking:
  # "the performance of the controller is satisfactory for most trajectory control
  # applications": the true tip's error over the whole run, m
  max_rms_error: 0.002
  max_error: 0.010
robustness:
  # "the robustness properties of sliding mode systems", with the nominal inertia Mn as its
  # only model: the run's law and gains, simulated on plants it is not told about
  payload_mass: 2.0          # kg at the tip
  friction_scale: 2.0        # x coulomb_friction
  max_error: 0.010           # m, for each of them
references:
  # the reference simulations (three runs of the run's length) are left out, the claims not
  # judged, for a run longer than this many samples: their memory and time grow with it
  # (about 0.6 kB and 50 us per sample and run here); 200000 is 200 s at 1 ms
  max_samples: 200000
