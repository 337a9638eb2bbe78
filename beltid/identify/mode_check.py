"""Does a table's ``mode`` column agree with the model? (``fit-ei``, ``fit-rayleigh``; issue 23)

A fit trusts the ``mode`` column: a table numbered by rank where a mode was missing (a node at
the sensor, a peak skipped) fits the wrong model frequency to every row above the gap, and the
least squares then still "converges". Before the fit, every row whose measured frequency lies
more than :data:`beltid.signal.mode_numbers.MODEL_MARGIN` (10 %) from the config's span model's
frequency of its mode is named in a warning, with the mode the model puts nearest
(:func:`beltid.signal.mode_numbers.label_contradictions`). The model is the config's, before any
fit (:class:`beltid.models.span_modes.SpanModes`: equation (11); for the damping tables of a
shaker test, the FE span with the transducer mass), so the check does not depend on what the
fit makes of the wrong labels.
"""

from __future__ import annotations

import numpy as np

from beltid.models.span_modes import SpanModes
from beltid.signal.mode_numbers import MODEL_MARGIN, label_contradictions

#: Rows named one by one in the warning; the rest are counted.
MAX_LISTED = 4


def _contradictions(tension_N, mode, frequency_Hz, modes: SpanModes):
    F = np.asarray(tension_N, float)
    f = np.asarray(frequency_Hz, float)
    m = np.asarray(mode, int)
    cache = {}
    predicted = []
    for Fi in F:
        if Fi not in cache:
            cache[Fi] = modes(Fi, float(np.nanmax(f)) if f.size else 0.0)
        predicted.append(cache[Fi])
    return label_contradictions(f, m, predicted)


def mode_label_warnings(tension_N, mode, frequency_Hz, cfg, *, shaker: bool, source: str = "",
                        lines=None) -> list[str]:
    """Warnings (strings) for the rows of a table whose ``mode`` contradicts the config's span
    model by more than 10 % (module docstring). ``frequency_Hz`` None (a damping table without
    frequencies): nothing to check. ``shaker``: the table comes from a shaker test (the
    transducer mass is in the model); then a table that matches the model without the
    transducer is said to. ``lines``: file line of each row, for the message."""
    if frequency_Hz is None or len(frequency_Hz) == 0:
        return []
    modes = SpanModes(cfg, shaker=shaker)
    bad = _contradictions(tension_N, mode, frequency_Hz, modes)
    if not bad:
        return []

    def row(i):
        return (f"row {int(lines[i])}" if lines is not None and len(lines) > i
                else f"point {i + 1}")

    listed = "; ".join(f"{row(i)}: mode {m} at {f:.5g} Hz, the model's mode {m} is at {fm:.5g} Hz"
                       + (f" (mode {j} at {fj:.5g} Hz is nearest)" if j != m else "")
                       for i, f, m, fm, j, fj in bad[:MAX_LISTED])
    more = f" and {len(bad) - MAX_LISTED} more" if len(bad) > MAX_LISTED else ""
    msg = (f"{source or 'the table'}: the mode column contradicts the model ({modes.description})"
           f" by more than {100 * MODEL_MARGIN:.0f} % at {len(bad)} of {len(frequency_Hz)} "
           f"point(s): {listed}{more}. Were the modes numbered by rank past a missing mode? "
           "Renumber them (beltid frequencies / circle-fit --config FILE number them by the "
           "model) or check the tension and EI of the config")
    out = [msg]
    if shaker and modes.masses:
        bare = SpanModes(cfg, shaker=True, transducer_kg=0.0)
        if not _contradictions(tension_N, mode, frequency_Hz, bare):
            out.append(f"{source or 'the table'}: its frequencies match the span WITHOUT the "
                       f"{1e3 * modes.masses[0][0]:g} g transducer (rig.transducer_mass_kg) that "
                       "the damping model puts at the excitation point: if the record was made "
                       "without it (e.g. a virtual shaker test without the transducer point mass), fit "
                       "with --set rig.transducer_mass_kg=0, else alpha and beta are biased")
    return out


__all__ = ["mode_label_warnings"]
