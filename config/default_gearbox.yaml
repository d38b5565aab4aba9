# gearbox_twin embedded default: the five-planet herringbone star gearbox of
# Zhang, Zhao, Zhai & Han (2025), J. Vibroengineering, doi:10.21595/jve.2025.24800,
# at 9000 rpm and rated load 9840 N m (paper Tables 3-4).
# SI units; angles typed by hand are in degrees (`_deg`). Where the paper gives no value,
# the comment says where ours comes from. Every value is configurable.
gears:
  arrangement: star            # paper: carrier fixed to the torsion bracket, ring bolted to output
  gear_type: herringbone       # paper: all gears herringbone
  sun_teeth: 48                # Table 3
  planet_teeth: 37             # (122 - 48) / 2: standard coaxial set
  ring_teeth: 122              # Table 3
  normal_module_m: 3.5e-3      # Table 3
  normal_pressure_angle_deg: 22.5  # Table 3
  helix_angle_deg: 20.0        # Table 3
  face_width_m: 0.040          # not given: 40 mm per half (b/d_sun = 0.45 per half, usual for
                               # aero star gears); overlap ratio 1.24 per half
  herringbone_gap_m: 0.020     # not given: relief groove between halves, 20 mm
  herringbone_sun_left_hand: left  # not given (sets each half's thrust direction only): the
                               # sun's apexes point in its sense of rotation
  herringbone_apex_offset_m: -0.021838214055972   # not given. 0 is the usual aligned apexes
                               # (halves in phase); this default keeps the halves staggered
                               # as all earlier results were (-2 z_h tan β, 48° of mesh phase):
                               # aligned, the default solver misses its rated-load acceleration
                               # criterion on sun.rz (1.07 % vs 1 %; docs/model.md §4, issue 15)
  addendum_coefficient: 1.0    # standard full-depth teeth (gives contact ratios 1.473 / 1.575)
  planet_angles_deg: [18.0, 90.0, 162.0, 234.0, 306.0]   # paper Section 2

bodies:
  dof_set: full                # 6 DOF per body: 42 DOF with the carrier fixed (paper Eq. 19)
  sun:                         # not given: steel blank, pitch radius 89.4 mm, bore 40 mm,
    mass_kg: 15.6              # width 100 mm: m = ρπ(r_o² − r_i²)L
    polar_inertia_kg_m2: 0.0743      # ½ m (r_o² + r_i²)
    diametral_inertia_kg_m2: 0.0501  # m (3(r_o² + r_i²) + L²) / 12
  planet:                      # mass implied by Table 5: 750 g mm at 10 × G6.3 → 14.6 kg
    mass_kg: 14.6
    polar_inertia_kg_m2: 0.0392      # hollow cylinder r_o = 68.9 mm, bore 25 mm
    diametral_inertia_kg_m2: 0.0318  # same cylinder, L = 100 mm
  ring:                        # mass implied by Table 5: 5011 g mm at 10 × G6.3 → 29.5 kg
    mass_kg: 29.5
    polar_inertia_kg_m2: 1.68        # ring r_i = 227 mm, r_o = 250 mm: ½ m (r_i² + r_o²)
    diametral_inertia_kg_m2: 0.865   # ½ I_p + m L² / 12
  carrier:                     # planetary, or star with a torsional carrier support
    mass_kg: 20.0
    polar_inertia_kg_m2: 0.30
    diametral_inertia_kg_m2: 0.17

supports:
  sun:                         # floating sun on its spline (paper Section 2): soft support
    stiffness: [2.0e7, 2.0e7, 1.0e7, 1.0e5, 1.0e5, 0.0]
    damping_ratio: 0.05
  ring:                        # semi-floating ring (paper Section 2); rz: 0 in star (the ring
    stiffness: [1.0e8, 1.0e8, 1.0e8, 5.0e6, 5.0e6, 0.0]   # turns); in planetary its torsional
                               # stiffness to the housing [N m/rad], 0 = held rigidly
    damping_ratio: 0.05
  carrier:                     # planetary: all but rz (the carrier is the output, rz 0); star:
    stiffness: [5.0e8, 5.0e8, 5.0e8, 1.0e7, 1.0e7, 0.0]   # rz only, the torsional stiffness of
                               # the torque reaction [N m/rad], 0 = fixed rigidly (the paper)
    damping_ratio: 0.05
  planet_bearing_left:         # angular contact ball bearing; 1e8-1e9 N/m is the usual range;
    stiffness: [5.0e8, 5.0e8, 2.0e8, 0.0, 0.0, 0.0]       # paper: left stiffer than right
    damping_ratio: 0.03
    axial_position_m: 0.060
  planet_bearing_right:
    stiffness: [3.0e8, 3.0e8, 1.0e8, 0.0, 0.0, 0.0]
    damping_ratio: 0.03
    axial_position_m: -0.060
  input_shaft_torsional_stiffness_n_m_rad: 1.0e6   # quill shaft ~ Ø75 mm × 0.25 m steel: GJ/L
  input_shaft_damping_ratio: 0.05

meshes:
  sun_planet:
    mean_stiffness_n_m: null   # derived: ISO 6336-1 c_γα · b / cos² β_b (9.4e8 N/m per half)
    iso_stiffness_n_mm_um: 18.8  # ISO 6336-1 method B for this geometry (facts.md)
    stiffness_harmonics:       # paper Eq. 5, k0 [1 + ε sin(Φ)]; ε not given: 0.1 is typical
      - {order: 1, amplitude: 0.10, phase_deg: 0.0}   # of helical gears with total contact ratio ≈ 2.7
    transmission_error:        # paper Eq. 7, e_s sin(Φ); 2 µm = the paper's smallest case
      - {order: 1, amplitude: 2.0e-6, phase_deg: 0.0}
    backlash_m: 200.0e-6       # paper Section 4 baseline (unilateral clearance b)
    damping_ratio: 0.05        # c = 2ζ√(k m_e); ζ ≈ 0.03-0.1 in the literature
  ring_planet:
    mean_stiffness_n_m: null
    iso_stiffness_n_mm_um: 21.7
    stiffness_harmonics:
      - {order: 1, amplitude: 0.10, phase_deg: 0.0}
    transmission_error:
      - {order: 1, amplitude: 2.0e-6, phase_deg: 0.0}
    backlash_m: 200.0e-6
    damping_ratio: 0.05

unbalance:
  balance_grade_mm_s: 6.3      # G6.3, usual for these rotors (paper Eq. 22)
  max_sun_speed_rpm: 9000.0    # the permissible unbalance uses the maximum operating speed
  # Phases (Table 5 gives magnitudes only) from: housing (every body from the housing's x
  # axis: equal phases move the planets together) | planet_position (each planet from its
  # own radial line: equal phases keep the planets' symmetry). docs/model.md §5.
  phase_reference: housing
  sun:     {multiple_of_permissible: 1.0, phase_deg: 0.0}   # balanced to grade
  planets:
    - {multiple_of_permissible: 1.0, phase_deg: 0.0}
    - {multiple_of_permissible: 1.0, phase_deg: 0.0}
    - {multiple_of_permissible: 1.0, phase_deg: 0.0}
    - {multiple_of_permissible: 1.0, phase_deg: 0.0}
    - {multiple_of_permissible: 1.0, phase_deg: 0.0}
  ring:    {multiple_of_permissible: 1.0, phase_deg: 0.0}

operating:
  sun_drive: speed             # the input shaft ties the sun to the drive's speed (torque: free sun)
  input_speed_rpm: 9000.0      # Table 4
  load_torque_n_m: 9840.0      # Table 4, on the output (ring)
  speed_slew_rad_s2: 500.0     # 0 → 9000 rpm in about 1.9 s
  torque_slew_n_m_s: 2.0e5     # rated load in about 50 ms
  max_input_speed_rad_s: 2100.0
  max_load_torque_n_m: 50000.0

solver:
  sample_rate_hz: 51200.0      # vibration sample rate
  method: auto                 # Kutta–Merson at 1 step per sample (as accurate as RK4 at 2), or RK4 where stiffer models make that cheaper (docs/solver.md)
  substeps: 1                  # steps per sample (raised for stability where a model needs it; docs/solver.md)
  reference_tolerance: 1.0e-9
  runaway_displacement_m: 0.01
  start_from_static_equilibrium: true
  locate_contact_events: true  # split steps at contact onset/loss (docs/solver.md)
  contact_substeps: 3          # steps per sample while the teeth rattle (after contact events; RK4 under `auto`; docs/solver.md)
  local_contact_correction: true  # correct steps with contact events through the switching meshes' rows (docs/solver.md)

outputs:
  load_sharing_window_s: 0.1

# Virtual sensors on the housing (docs/sensors.md): what the node publishes as `vibration`.
# Not from the paper: two radial accelerometers (over planet 1 and between planets 1 and 2)
# with the defaults of a typical industrial ICP accelerometer, and once-per-revolution
# tachometers on the input and output shafts for order tracking and time-synchronous averaging.
sensors:
  seed: 1
  accelerometers:
    - {name: acc_planet1, angle_deg: 18.0, direction: radial}
    - {name: acc_top, angle_deg: 90.0, direction: radial}
  tachometers:
    - {name: tach_input, shaft: input, signal: pulse, pulses_per_rev: 1}
    - {name: tach_output, shaft: output, signal: pulse, pulses_per_rev: 1}

# Model fidelity (docs/shaft_model.md): `rigid` (the lumped model above), `flexible_reduced`
# (each member's shaft as Timoshenko finite elements, Craig-Bampton reduced: real time) or
# `flexible_full` (unreduced: the offline reference). With a flexible fidelity the gear is a
# rigid disk with the `bodies` mass and inertias at `gear_station`, and the shaft bearings
# below replace `supports` for that member. The paper gives no shaft dimensions: these are
# sized from the torque and the gear geometry (steel, τ = 16 T / π d³ (1 − (d_i/d)⁴)).
model:
  fidelity: rigid
  cutoff_frequency_hz: 20000.0   # fixed-interface modes kept below 20 kHz (2.8 × the 7.2 kHz
                                 # mesh frequency): system modes up to the mesh frequency within
                                 # 0.1 % of the unreduced model (docs/shaft_model.md)
  shafts:
    sun:                         # sun gear on the input quill shaft (z = 0 at the gear centre)
      gear_station: 0
      material: {youngs_modulus_pa: 2.06e11, poissons_ratio: 0.3, density_kg_m3: 7850.0}
      rayleigh: {alpha_per_s: 0.0, beta_s: 6.4e-7}   # ζ = βω/2: 1 % at 5 kHz (steel, joints)
      segments:                  # quill Ø75 mm × 0.25 m, the rigid model's input shaft
        - {length_m: 0.25, outer_diameter_m: 0.075, subdivisions: 5}   # (GJ/L = 1.0e6 N m/rad);
      bearings:                  # input torque 9840/(122/48) = 3872 N m: τ = 47 MPa
        - {name: sun_support, station: 0, stiffness: [2.0e7, 2.0e7, 1.0e7, 1.0e5, 1.0e5, 0.0],
           damping_ratio: 0.05}  # the floating sun's spline, as supports.sun
        - {name: input_shaft, station: 1, stiffness: [1.0e8, 1.0e8, 0.0, 0.0, 0.0, 1.0e7],
           damping_ratio: 0.05}  # drive coupling: pinned laterally; torsionally 10 × the quill
    planet:                      # planet gear with its two journals (bearings at ±60 mm, as
      gear_station: 1            # supports.planet_bearing_*)
      material: {youngs_modulus_pa: 2.06e11, poissons_ratio: 0.3, density_kg_m3: 7850.0}
      rayleigh: {alpha_per_s: 0.0, beta_s: 6.4e-7}   # ζ = βω/2: 1 % at 5 kHz (steel, joints)
      segments:                  # journals Ø60/40 mm (config/shaft_planet.yaml); bending at the
        - {length_m: 0.06, outer_diameter_m: 0.060, inner_diameter_m: 0.040, subdivisions: 3}
        - {length_m: 0.06, outer_diameter_m: 0.060, inner_diameter_m: 0.040, subdivisions: 3}
      bearings:                  # root under 2 × 8.7 kN tooth force: σ ≈ 31 MPa
        - {name: bearing_right, station: 0, stiffness: [3.0e8, 3.0e8, 1.0e8, 0.0, 0.0, 0.0],
           damping_ratio: 0.03}
        - {name: bearing_left, station: 2, stiffness: [5.0e8, 5.0e8, 2.0e8, 0.0, 0.0, 0.0],
           damping_ratio: 0.03}
    ring:                        # ring gear bolted to the output shaft
      gear_station: 0
      material: {youngs_modulus_pa: 2.06e11, poissons_ratio: 0.3, density_kg_m3: 7850.0}
      rayleigh: {alpha_per_s: 0.0, beta_s: 6.4e-7}   # ζ = βω/2: 1 % at 5 kHz (steel, joints)
      segments:                  # output shaft Ø120/80 mm × 0.30 m: 9840 N m gives τ = 36 MPa
        - {length_m: 0.30, outer_diameter_m: 0.120, inner_diameter_m: 0.080, subdivisions: 6}
      bearings:
        - {name: ring_support, station: 0, stiffness: [1.0e8, 1.0e8, 1.0e8, 5.0e6, 5.0e6, 0.0],
           damping_ratio: 0.05}  # the semi-floating ring's support, as supports.ring
        - {name: output_bearing, station: 1, stiffness: [5.0e8, 5.0e8, 0.0, 0.0, 0.0, 0.0],
           damping_ratio: 0.03}  # output bearing (rolling element, 5e8 N/m as the planets')
