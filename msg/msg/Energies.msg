# Mechanical energies at one instant (Eqs. 26-27 of Zhang et al. 2025), in joules.
std_msgs/Header header
# Kinetic energy of the vibratory motion of each body [J] (1/2 v^T M v about the nominal motion).
string[] body_names
float64[] kinetic_energy_j
# Strain energy stored in each support (bearing) [J] (1/2 x^T K x).
string[] support_names
float64[] support_strain_energy_j
# Strain energy stored in each gear mesh [J] (1/2 k(t) g(delta)^2).
string[] mesh_names
float64[] mesh_strain_energy_j
