"""The one defaults table: rig and belt values used when no ``--config`` is given, and the
numerical defaults of the fits. Values are those of the published 5PK1200 rig (MODEL.md §4,
data/paper-5pk1200/README.md); ``configs/5pk1200.toml`` holds the same values (a test checks it).
"""

DEFAULT_CONFIG = {
    "belt": {
        "name": "5PK1200",
        "ribs": 5,
        "length_m": 1.2,
        "mass_per_length_kg_m": 0.096,
        "EA_N_per_rib": 30400.0,
        "cA_Ns_per_rib": 4.1,
        "EI_Nm2_per_rib": 9.6e-3,
        "alpha_1_s": 0.0,
        "beta_s": 0.0,
    },
    "rig": {
        "pulley_radius_m": 0.027,
        "center_distance_m": 0.515,
        "friction": 1.2,
        "transducer_mass_kg": 0.020,
        "excitation_position_m": 0.0,
        "sensor_positions_m": {"quarter": 0.12875, "sixth": 0.08583},
        "span_sensor_positions_m": {"mid": 0.2575, "quarter": 0.12875},
    },
    "simulator": {
        "elements": 96,                  # drive: 0.02 % converged (ancf/NOTES.md); 32 is 0.6 % off
        "graded": True,
        "pulleys": "free",               # revolute joints to ground (MODEL.md §2); "fixed" holds them
        "pulley_inertia_kg_m2": 1.3e-4,
        "friction": "penalty-stick",     # "penalty-stick" | "regularised" | "lcp" | "none"
        "mode_pairs": "weighted",        # upper-span frequency of a top/bottom mode pair
        "slider_mass_kg": 10.0,          # tensioner slider carrying the force 2F (drive)
        "penetration_ratio": 1.0e-4,     # penalty contact: target penetration / pulley radius
        "gravity": False,                # gravity on belt and masses (belt-weight: static stretch)
        "rho_inf": 0.8,                  # generalised-alpha spectral radius at infinity
    },
    "effects": {},
}

#: Numerical defaults of the fits.
FIT = {
    "max_nfev": 200,          # least-squares function evaluations before "not converged"
    "ftol": 1e-12,
    "xtol": 1e-12,
    "check_disagreement": 0.05,  # relative disagreement of decay checks that triggers a warning
}
