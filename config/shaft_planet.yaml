# Planet (star) gear shaft of the herringbone star gearbox of Zhang et al. 2025
# (J. Vibroengineering, doi:10.21595/jve.2025.24800), as a gearbox_twin ShaftLineConfig.
#
# The paper gives the gear data (Table 3: planet 37 teeth, normal module 3.5 mm, normal
# pressure angle 22.5 deg, helix 20 deg, herringbone; hence transverse module
# 3.5/cos 20 deg = 3.7246 mm, pitch radius 37 * 3.7246 / 2 = 68.90 mm, tip radius
# 68.90 + 3.5 = 72.40 mm, root radius 68.90 - 1.25 * 3.5 = 64.53 mm) and says each planet is
# carried by two angular-contact ball bearings whose right support is softer than the left
# (Sec. 2, Sec. 5). It gives NO shaft dimensions, face widths, bearing stiffnesses or
# material. Every such number below is an engineering choice, stated with its reason; none
# was tuned to reproduce the paper's Table 1.
#
# Layout along z (stations 0..7), bearing centres at z = 0 and z = 150 mm:
#   0 left bearing | 25 mm journal | 1 gear face | 2 x 20 mm left helix | 3 | 20 mm groove |
#   4 | 2 x 20 mm right helix | 6 gear face | 25 mm journal | 7 right bearing
material:
  # Case-carburising gear steel (18CrNiMo7-6 class): E = 206 GPa, nu = 0.3, rho = 7850 kg/m^3
  # (typical handbook values; the paper names no material).
  youngs_modulus_pa: 2.06e11
  poissons_ratio: 0.3
  density_kg_m3: 7850.0
segments:
  # Journal to the left bearing: OD 60 mm = bore of a 7212-size angular-contact bearing
  # (d = 60 mm, B = 22 mm); 25 mm = half the bearing width (11 mm) + 14 mm shoulder/spacer.
  # Hollow (40 mm bore) like most planet shafts, to save mass and pass oil.
  - { length_m: 0.025, outer_diameter_m: 0.060, inner_diameter_m: 0.040, subdivisions: 4 }
  # Left helix, 40 mm face width (chosen: face/pitch-diameter ratio ~0.3 per helix, usual for
  # aero star gears), as two 20 mm segments so that a node sits at the helix centre. Beam
  # equivalent of the gear body (paper, Sec. 2): solid ring out to the root diameter
  # 129.06 mm; the teeth are added as disks below.
  - { length_m: 0.020, outer_diameter_m: 0.12906, inner_diameter_m: 0.040, subdivisions: 2 }
  - { length_m: 0.020, outer_diameter_m: 0.12906, inner_diameter_m: 0.040, subdivisions: 2 }
  # Central groove between the helices (hob run-out), 20 mm wide, cut 4.5 mm below the root
  # (OD 120 mm).
  - { length_m: 0.020, outer_diameter_m: 0.120, inner_diameter_m: 0.040, subdivisions: 2 }
  # Right helix, mirror of the left.
  - { length_m: 0.020, outer_diameter_m: 0.12906, inner_diameter_m: 0.040, subdivisions: 2 }
  - { length_m: 0.020, outer_diameter_m: 0.12906, inner_diameter_m: 0.040, subdivisions: 2 }
  # Journal to the right bearing.
  - { length_m: 0.025, outer_diameter_m: 0.060, inner_diameter_m: 0.040, subdivisions: 4 }
disks:
  # Tooth mass of each helix: the tooth ring between root (64.53 mm) and tip (72.40 mm) radius
  # is roughly half solid, which we take as a full ring from the root to the pitch radius
  # (68.90 mm), 40 mm wide, at the helix centre. It adds mass and inertia, no stiffness.
  - { station: 2, outer_diameter_m: 0.13780, inner_diameter_m: 0.12906, width_m: 0.040 }
  - { station: 5, outer_diameter_m: 0.13780, inner_diameter_m: 0.12906, width_m: 0.040 }
bearings:
  # Support = bearing + carrier + flexible part, lumped (paper, Sec. 2, ref. [27]). Radial
  # stiffness of a preloaded 7212 angular-contact ball bearing is of order 2-4e8 N/m; in series
  # with carrier flexibility we take 2.0e8 N/m left and 1.5e8 N/m right (the paper states the
  # right support is the softer one). Isotropic, no cross-coupling (ball bearings). Axial
  # 1.0e8 N/m (angular contact). Damping 1000 N s/m, a usual order for rolling bearings
  # (no squeeze-film damper mentioned in the paper).
  - station: 0
    kxx_n_per_m: 2.0e8
    kyy_n_per_m: 2.0e8
    kzz_n_per_m: 1.0e8
    cxx_n_s_per_m: 1000.0
    cyy_n_s_per_m: 1000.0
    czz_n_s_per_m: 1000.0
  - station: 7
    kxx_n_per_m: 1.5e8
    kyy_n_per_m: 1.5e8
    kzz_n_per_m: 1.0e8
    cxx_n_s_per_m: 1000.0
    cyy_n_s_per_m: 1000.0
    czz_n_s_per_m: 1000.0
analysis:
  # Complete modal basis (exact); report the 12 lowest modes per speed. The torsional
  # rigid-body mode (free planet spin, no mesh in this single-shaft model) is below
  # min_frequency_hz and dropped.
  max_modes: 12
  min_frequency_hz: 1.0
# Operating speed of the planet: sun 9000 r/min (Table 4) = 150 Hz; planet 150 * 48/37
# = 194.6 Hz (the paper's f_pi) = 1222.7 rad/s.
