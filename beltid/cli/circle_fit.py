"""``beltid circle-fit``: modal damping ratios by circle fit of FRFs (docs/model.md §4.3, eq. (12))."""

from __future__ import annotations

import csv
import io
import sys

import click

from beltid.cli.options import (check_plot_path, config_options, guarded, lazy_plotter,
                                output_options)

#: Columns of ``--format csv``: one row per (tension, sensor, mode); a damping table (docs/data.md §4)
#: that is also a frequencies table (docs/data.md §2).
CSV_COLUMNS = ("tension_N", "sensor", "mode", "frequency_Hz", "damping_ratio",
               "damping_ratio_std", "loss_factor")
#: Fits drawn in one --plot figure (one row each).
MAX_PLOTTED = 12


def damping_csv(fits) -> str:
    """The ``--format csv`` text: header :data:`CSV_COLUMNS`, one row per fit."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for ft in fits:
        w.writerow(["" if ft.tension_N is None else f"{ft.tension_N:g}", ft.sensor or "",
                    int(ft.mode), repr(float(ft.frequency_Hz)), repr(float(ft.damping_ratio)),
                    repr(float(ft.damping_ratio_std)), repr(float(ft.loss_factor))])
    return buf.getvalue()


def damping_table_text(fits, damping: str) -> str:
    """A readable summary, one line per (tension, sensor, mode)."""
    out = [f"circle-fit: {len(fits)} mode fit(s), {damping} damping "
           f"({'receptance' if damping == 'hysteretic' else 'mobility'} circle, equation (12))",
           f"  {'tension_N':>9}  {'sensor':<10} {'mode':>4} {'f_r_Hz':>10} {'f_peak_Hz':>10} "
           f"{'damping_ratio':>13} {'± std':>9} {'loss_factor':>11} {'points':>6} {'pairs':>6} "
           f"{'|A_r|_1/kg':>10} {'arg_deg':>7}"]
    for ft in fits:
        out.append(f"  {('-' if ft.tension_N is None else f'{ft.tension_N:g}'):>9}  "
                   f"{str(ft.sensor or '-'):<10} {ft.mode:>4} {ft.frequency_Hz:>10.5g} "
                   f"{ft.frequency_peak_Hz:>10.5g} {ft.damping_ratio:>13.4g} "
                   f"{ft.damping_ratio_std:>9.2g} {ft.loss_factor:>11.4g} {ft.n_points:>6} "
                   f"{ft.n_pairs:>6} {ft.modal_constant_abs:>10.4g} "
                   f"{ft.modal_constant_phase_deg:>7.1f}")
    return "\n".join(out) + "\n"


@click.command("circle-fit")
@click.argument("frf_path", metavar="FRF", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--band", "bands", multiple=True, metavar="LO:HI",
              help="Frequency band of a mode in Hz, once per mode in mode order (repeatable). "
                   "Default: peaks found automatically.")
@click.option("--modes", "n_modes", type=click.IntRange(min=1), default=None,
              help="Report modes 1..N (default: every peak above the noise floor); a mode not "
                   "found is warned about.")
@click.option("--numbering", type=click.Choice(["model", "harmonic", "rank"]), default=None,
              help="Mode numbers of automatic peaks, pooled over the FRFs of one tension (the "
                   "same frequency, the same number at every sensor; a missing mode leaves a "
                   "gap). model: the nearest mode of the config's span with the transducer mass "
                   "rig.transducer_mass_kg at rig.excitation_position_m, within 10 % (default "
                   "with --config or --set; a peak farther from every mode is not reported, with "
                   "a warning); harmonic: the harmonic order of a string-like span (default "
                   "otherwise; falls back to rank with a warning); rank: frequency order.")
@click.option("--damping", type=click.Choice(["hysteretic", "viscous"]), default="hysteretic",
              show_default=True,
              help="hysteretic: receptance circle, equation (12); viscous: mobility circle.")
@click.option("--min-coherence", type=click.FloatRange(0, 1), default=None,
              help="Leave out FRF lines of lower coherence.")
@click.option("--tension-N", "tension_N", type=float, default=None,
              help="Tension (N) for FRFs whose file does not give one.")
@click.option("--kind", type=click.Choice(["receptance", "mobility", "accelerance"]),
              default=None, help="UFF only: FRF kind when the file does not say.")
@config_options
@output_options
@guarded
def command(frf_path, bands, n_modes, numbering, damping, min_coherence, tension_N, kind,
            config_path, overrides, fmt, store_path, plot_path):
    """Damping ratio, loss factor, natural frequency and modal constant of each mode of each FRF
    by circle fit (docs/model.md §4.3).

    FRF is an frf table (frequency_Hz,re,im[,tension_N][,sensor][,coherence]; '-' reads stdin,
    e.g. from `beltid frf ... --format csv`) or a UFF dataset-58 file (.uff/.unv).
    `--format csv` prints one row per (tension, sensor, mode):

    \b
    tension_N,sensor,mode,frequency_Hz,damping_ratio,damping_ratio_std,loss_factor
    """
    from beltid import api
    from beltid.cli.options import finish
    plot_circle_fits = lazy_plotter("beltid.report.plot_frf", "plot_circle_fits")
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    result = api.circle_fit(frf_path, bands=list(bands), n_modes=n_modes, damping=damping,
                            min_coherence=min_coherence, tension_N=tension_N, kind=kind,
                            numbering=numbering, config=config_path, set=overrides)
    fits, frfs, provenance = result.artifacts["fits"], result.artifacts["frfs"], result.input_files
    stdout = None
    if fmt == "csv":
        stdout = damping_csv(fits)
    elif fmt == "table":
        stdout = damping_table_text(fits, damping)
    def plotter(_res, path):
        if len(fits) > MAX_PLOTTED:
            click.echo(f"beltid: the figure shows the first {MAX_PLOTTED} of {len(fits)} fits",
                       err=True)
        plot_circle_fits(fits, path, frfs=frfs, max_rows=MAX_PLOTTED)

    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plotter,
           argv=["beltid"] + sys.argv[1:], input_files=provenance, started_utc=started,
           stdout_data=stdout)
