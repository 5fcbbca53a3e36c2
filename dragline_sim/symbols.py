"""The thesis's symbols and this code's names, in one place.

Every parameter the thesis writes as a symbol has one descriptive name here; configs (TOML) and
code use the names, reports may print the symbols. Units are SI throughout.

========================  ======================  ==========================================
thesis symbol             name in code / TOML     meaning (unit)
========================  ======================  ==========================================
E*                        effective_modulus       contact effective modulus (Pa), eq. 3.19
k*                        stiffness_ratio         normal-to-shear stiffness ratio (-), 3.20
mu                        friction                contact (Coulomb) friction coefficient (-)
k_n                       normal_stiffness        normal spring stiffness (N/m)
k_s                       shear_stiffness         shear spring stiffness (N/m)
beta_n                    normal_damping_ratio    normal critical-damping ratio (-), 3.13
beta_s                    shear_damping_ratio     shear critical-damping ratio (-), 3.13
mu_r                      rolling_friction        rolling resistance coefficient (-), Ai 2011
eta_r                     rolling_damping_ratio   rolling critical-damping ratio (-), Ai 2011
Gamma                     surface_energy          cohesion surface energy (J/m^2), JKR pull-off
k_c                       cohesion_energy_density contact-area (SJKR) cohesion (J/m^3)
m_c                       contact_mass            m1 m2/(m1+m2) ball-ball, m1 ball-facet (kg)
U_n                       overlap                 normal overlap, positive in contact (m)
alpha                     crossing_fraction       part of a step spent in contact, 3.11 (-)
E_k                       strain_energy           energy stored in contact springs (J), 3.15
E_mu                      slip_work               energy dissipated by friction (J), 3.16
E_beta                    dashpot_work            energy dissipated by dashpots (J), 3.18
E_ym                      youngs_modulus          specimen Young's modulus (Pa), 3.23
E_rm                      resilient_modulus       specimen resilient modulus (Pa), 3.24
v_pr                      poisson_ratio           specimen Poisson's ratio (-), 3.25
mu_f                      friction_coefficient    specimen friction coefficient (-), 3.26
E_sm                      shear_modulus           specimen shear modulus (Pa), 3.27
========================  ======================  ==========================================

Sign conventions differ from the thesis (PFC) in one place: the thesis writes overlap as
``U_n < 0`` in contact and compressive normal forces as negative; here ``overlap > 0`` in contact
and the normal force magnitude is non-negative when compressive.
"""

THESIS_SYMBOLS: dict[str, str] = {
    "E*": "effective_modulus",
    "k*": "stiffness_ratio",
    "mu": "friction",
    "k_n": "normal_stiffness",
    "k_s": "shear_stiffness",
    "beta_n": "normal_damping_ratio",
    "beta_s": "shear_damping_ratio",
    "mu_r": "rolling_friction",
    "eta_r": "rolling_damping_ratio",
    "Gamma": "surface_energy",
    "k_c": "cohesion_energy_density",
    "m_c": "contact_mass",
    "U_n": "overlap",
    "alpha": "crossing_fraction",
    "E_k": "strain_energy",
    "E_mu": "slip_work",
    "E_beta": "dashpot_work",
    "E_ym": "youngs_modulus",
    "E_rm": "resilient_modulus",
    "v_pr": "poisson_ratio",
    "mu_f": "friction_coefficient",
    "E_sm": "shear_modulus",
}
