"""Make the example records of the README (virtual rig, beltid simulate; run from anywhere):

* ``resp_396N.csv``: free response of the span at 396 N after a 0.01 mm pluck at L_sp/5,
  ``time_s,disp_mid_m,disp_quarter_m`` (input of ``beltid frequencies``): 16-element ANCF span,
  generalised-alpha at dt = 1e-5 s (period error 1.3e-5 on mode 3, below the 2.5e-4 of EI's
  share of f^2 that a fit sees), 1 s at 2 kHz.
* ``shaker_396N.csv``: the shaker test of the same span, a band-limited (250 Hz) random force of
  0.1 N rms at rig.excitation_position_m, ``time_s,force_N,disp_quarter_m`` (input of
  ``beltid frf``): 18.5 s, generalised-alpha at dt = 1e-5 s (the default step's period error,
  6e-4 on mode 3 at 190 Hz, biased EI from fit-frf by 2.8 %; at 1e-5 s fit-frf returns EI, alpha
  and beta within 2 sigma, issue 23), about 5 min.

The shipped config (published damping, configs/5pk1200.toml) throughout. Both files stay below
2 MB. Takes a few minutes.
"""

import sys
from pathlib import Path

from beltid.cli.main import cli

HERE = Path(__file__).resolve().parent
COMMON = ["--model", "span", "--elements", "16", "--tension-N", "396"]

RUNS = [
    ["simulate", "free", *COMMON, "--t-end", "1.0", "--dt", "1e-5",
     "--records", str(HERE / "resp_396N.csv")],
    ["simulate", "frf", *COMMON, "--method", "time", "--fmax", "200", "--lines", "801", "--dt", "1e-5",
     "--set", "rig.sensor_positions_m={quarter=0.12875}", "--records", str(HERE / "shaker_396N.csv")],
]


def main(argv=None):
    which = set(argv or sys.argv[1:])
    for args in RUNS:
        name = Path(args[-1]).name
        if which and name not in which:
            continue
        print("beltid " + " ".join(args), file=sys.stderr)
        cli.main(args, standalone_mode=False, prog_name="beltid")
        size = (HERE / name).stat().st_size
        print(f"{name}: {size / 1e6:.2f} MB", file=sys.stderr)
        assert size < 2e6, f"{name} is {size} bytes, more than 2 MB"


if __name__ == "__main__":
    main()
