"""The one defaults table: rig and belt values used when no ``--config`` is given, and the
numerical defaults of the fits. Values are those of the published 5PK1200 rig (docs/model.md §4,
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
        "alpha_1_s": 2.8,                # published Rayleigh damping (1/s)
        "beta_s": 1.8e-4,                # published, on the bending stiffness (s)
    },
    "rig": {
        "pulley_radius_m": 0.027,
        "center_distance_m": 0.515,
        "friction": 1.2,
        "transducer_mass_kg": 0.020,
        "excitation_position_m": 0.0258,  # shaker near the left end, ~L_sp/20 (assumed)
        "sensor_positions_m": {"quarter": 0.12875, "sixth": 0.08583},
        "span_sensor_positions_m": {"mid": 0.2575, "quarter": 0.12875},
    },
    "simulator": {
        "elements": 96,                  # drive: 0.02 % converged (ancf/NOTES.md); 32 is 0.6 % off
        "graded": True,
        "pulleys": "free",               # revolute joints to ground (docs/model.md §2); "fixed" holds them
        "pulley_inertia_kg_m2": 1.3e-4,
        "friction": "penalty-stick",     # "penalty-stick" | "regularised" | "lcp" | "none"
        "mode_pairs": "weighted",        # upper-span frequency of a top/bottom mode pair
        "slider_mass_kg": 10.0,          # tensioner slider carrying the force 2F (drive)
        "penetration_ratio": 1.0e-4,     # penalty contact: target penetration / pulley radius
        "gravity": False,                # gravity on belt and masses of span/drive (belt-weight: always on)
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


# ---- simulation (beltid simulate, the virtual rig, the fits' time routes) ----------------------

MODELS = ("span", "drive", "belt-weight")
SOLUTIONS = ("static", "modes", "free", "frf")
INTEGRATORS = ("generalized-alpha", "rk4", "lsoda")
STEP_ORDER = {"generalized-alpha": 2, "rk4": 4}   # convergence order of the fixed-step integrators
FRF_METHODS = ("linear", "time")
#: Span force when ``--tension-N`` is not given (the lowest tension of the published campaign).
DEFAULT_TENSION_N = 198.0
#: Belt-weight specimen when not given (docs/model.md §4.1: L = 0.3 m of the three, m = 66.4 kg).
DEFAULT_SPECIMEN_LENGTH_M = 0.3
DEFAULT_SPECIMEN_MASS_KG = 66.4
#: A force point closer than this fraction of the span to a span end is "at the tangent point".
END_ZONE_FRACTION = 0.02
#: Where the force goes when the configured excitation point is at a span end: L_sp/20 from the
#: left tangent point (near the left end, as the rig's shaker; modes 1-3 respond with
#: sin(k pi / 20) = 0.16, 0.31, 0.45 of their peak).
DEFAULT_FORCE_FRACTION = 0.05
#: Default pluck point: L_sp/5 from the left tangent point (modes 1-4 excited by
#: sin(k pi/5)/k^2 = 0.59, 0.24, 0.11, 0.04; no node of mode 1-4 there).
DEFAULT_PLUCK_FRACTION = 0.2
#: Default pluck amplitude (m). Small on purpose: a transverse amplitude a stretches the span and
#: raises every mode by about EA (pi a / L)^2 / (16 F) (Kirchhoff-Carrier), 0.25 % at a = 1 mm,
#: 198 N; at 0.1 mm 2.5e-5, which biases EI from a round trip by several sigma of the (noise-free)
#: record; at 0.01 mm 2.5e-7, below the frequencies' uncertainty.
DEFAULT_AMPLITUDE_M = 1e-5
#: Free response: upper-span modes compared with the linearised ones when --modes is not given.
DEFAULT_FREE_MODES = 3
#: FRF band and resolution defaults (Hz, lines).
DEFAULT_FMIN_HZ = 5.0
DEFAULT_FMAX_HZ = 300.0
DEFAULT_LINES = 500
#: Lines of a linearised FRF (cheap): 0.1 Hz spacing over 5-300 Hz, a few lines inside the
#: half-power band of every span mode at the config's damping (circle-fit needs >= 3).
DEFAULT_LINES_LINEAR = 3000
#: Time-domain FRF: Welch averages (50 % overlap, Hann) and RMS of the random force (N).
DEFAULT_AVERAGES = 8
DEFAULT_FORCE_RMS_N = 0.1
#: Linearised FRF solver (beltid.ancf.frf.frf_vectors): "auto" picks the reduced (rational
#: Krylov) sweep from this many degrees of freedom, the exact complex-mode expansion below.
FRF_REDUCED_MIN_DOF = 100
#: Bound on the reduced sweep's measured error, relative to each response's peak |H| in the band
#: (exact solves at the lines of largest residual; docs/model.md §3).
FRF_REDUCED_TOL = 1e-8
