# Paper scenario (Zhang, Zhao, Zhai & Han 2025, J. Vibroengineering, doi:10.21595/jve.2025.24800)
# as overrides of the embedded default (config/default_gearbox.yaml). Load with
# `--config` like a full config; `scenario:` is metadata for the studies/report tools.
scenario:
  name: load_1pct
  group: load
  paper: "Fig. 6"
  claim: "Light load: teeth separate and impact."
  unbalance_case: 2
  duration_s: 0.2
  settle_s: 0.05
base: default
overrides:
  operating.load_torque_n_m: 98.4   # 1 % of rated 9840 N m (Table 4)
  unbalance.sun.multiple_of_permissible: 0.0        # Table 5: sun not unbalanced
  unbalance.sun.mass_eccentricity_kg_m: null
  unbalance.planets.0.mass_eccentricity_kg_m: 7.5e-4   # Table 5: 750 g mm, phase 0
  unbalance.planets.0.phase_deg: 0.0
  unbalance.planets.1.mass_eccentricity_kg_m: 0.0
  unbalance.planets.1.phase_deg: 0.0
  unbalance.planets.2.mass_eccentricity_kg_m: 0.0
  unbalance.planets.2.phase_deg: 0.0
  unbalance.planets.3.mass_eccentricity_kg_m: 0.0
  unbalance.planets.3.phase_deg: 0.0
  unbalance.planets.4.mass_eccentricity_kg_m: 0.0
  unbalance.planets.4.phase_deg: 0.0
  unbalance.ring.mass_eccentricity_kg_m: 0.0
  unbalance.ring.phase_deg: 0.0
