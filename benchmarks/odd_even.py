#!/usr/bin/env python
"""The odd/even split of the drive's upper-span modes, variant by variant (NOTES.md, "The odd/even
split"): which longitudinal path, when released, brings modes 1 and 3 back to the pinned span.

Run ``python benchmarks/odd_even.py [--elements N] [--tension F]`` (default 128 elements, 198 N;
~10 s). For each variant it prints the members of the span-order pairs 1-3 (the linearised modes
carrying order k, as in ``upper_span_frequencies``) and the lower member's deviation from the
pinned-span formula (11) over the drive's span length.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import beltid.ancf as ancf

VARIANTS = [
    ("base (stick, pulleys held, slider 10 kg)", {}),
    ("frictionless contact (belt slides round the pulleys)", dict(friction="none")),
    ("pulleys free to rotate (J = 1.3e-4 kg m^2)", dict(pulleys="free")),
    ("slider held", dict(slider="fixed")),
    ("slider 0.1 kg", dict(slider_mass=0.1)),
    ("EA x 10", dict(EA=10 * ancf.RIG["EA"])),
    ("EA / 10", dict(EA=ancf.RIG["EA"] / 10)),
    ("EI / 10 (transition 3x shorter)", dict(EI=ancf.RIG["EI"] / 10)),
]


def pairs(system, min_weight=0.05):
    """Per span order 1-3: the frequencies (Hz) of the modes with weight >= min_weight."""
    _, m, W = ancf.upper_span_frequencies(system, 3, full_output=True)
    return [np.sort(m.frequency_Hz[W[:, k] >= min_weight]) for k in range(3)]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, default=128)
    ap.add_argument("--tension", type=float, default=198.0)
    a = ap.parse_args(argv)
    F = a.tension
    print(f"drive, {a.elements} elements, F = {F:g} N, continuous contact (9 points/element); pair "
          "members of span orders 1-3 (Hz), lower member vs (11) in %")
    print(f"{'variant':54s} {'mode 1 pair':>20s} {'mode 2 pair':>20s} {'mode 3 pair':>20s}   vs (11): 1, 2, 3")
    for label, kw in VARIANTS:
        t0 = time.perf_counter()
        s = ancf.build_drive(F, a.elements, **kw)
        L = s.info["upper_span"]["length_m"]
        EI = kw.get("EI", ancf.RIG["EI"])
        f11 = ancf.pinned_span_frequencies(EI, ancf.RIG["rho"], F, L)
        p = pairs(s)
        cells = [" / ".join(f"{f:.2f}" for f in pk) if pk.size else "-" for pk in p]
        dev = [f"{(pk[0] / f - 1) * 100:+.2f}" if pk.size else "nan" for pk, f in zip(p, f11)]
        print(f"{label:54s} {cells[0]:>20s} {cells[1]:>20s} {cells[2]:>20s}   {', '.join(dev)}"
              f"   ({time.perf_counter() - t0:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
