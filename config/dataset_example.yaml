# Example scenario grid for `gearbox_twin dataset --config config/dataset_example.yaml --out DIR`
# (docs/sensors.md, "Labelled data sets"). 4 scenarios × 2 speeds × 2 loads × 1 seed = 16 runs
# of 0.5 s recorded at 51.2 kHz: 1.5 MB of CSV each with the default two accelerometers and
# two tachometers, 24 MB in all (measured 2026-12-25).
dataset:
  base: default                 # the embedded gearbox (or a config / override file, relative here)
  overrides: {}                 # dotted paths applied to every run, e.g. {sensors.seed: 3}
  duration_s: 0.5               # recorded per run
  settle_s: 0.1                 # simulated first, not recorded (start transient)
  speeds_rpm: [6000.0, 9000.0]  # input (sun) speed; 9000 rpm is the paper's operating point
  loads_n_m: [4920.0, 9840.0]   # half and rated load (paper Table 4)
  seeds: [1]                    # sensor-noise seeds
  scenarios:
    - {name: healthy, faults: []}
    - name: sun_crack
      faults: [{kind: tooth_crack, member: sun, tooth: 3, severity: 0.5, onset_s: 0.2}]
    - name: planet1_spall
      faults: [{kind: spall, member: planet1, tooth: 10, severity: 2.0e-5}]
    - name: ring_crack_ramp
      faults: [{kind: tooth_crack, member: ring, tooth: 40, severity: 0.6, onset_s: 0.1, ramp_s: 0.4}]
