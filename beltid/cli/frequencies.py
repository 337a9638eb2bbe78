"""``beltid frequencies``: span natural frequencies from free responses (docs/model.md §4.2, docs/data.md §2)."""

from __future__ import annotations

import csv
import io
import sys

import click

from beltid.cli.options import (check_plot_path, config_options, guarded, lazy_plotter,
                                output_options)

#: Columns of ``--format csv``: a frequencies table (docs/data.md §2) that ``beltid fit-ei -`` reads.
CSV_COLUMNS = ("tension_N", "sensor", "mode", "frequency_Hz", "uncertainty_Hz")


def frequencies_csv(rows) -> str:
    """The ``--format csv`` text: header :data:`CSV_COLUMNS`, one row per (tension, sensor, mode)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(CSV_COLUMNS)
    for r in rows:
        w.writerow([f"{r['tension_N']:g}", r["sensor"], int(r["mode"]), repr(float(r["frequency_Hz"])),
                    repr(float(r["uncertainty_Hz"]))])
    return buf.getvalue()


def frequencies_text(rows, message) -> str:
    """A readable summary, one line per (tension, sensor, mode)."""
    out = [f"frequencies: {message} (undamped natural frequencies, damped-sinusoid fit; 1-sigma)",
           f"  {'tension_N':>9}  {'sensor':<10} {'mode':>4} {'frequency_Hz':>12} {'± Hz':>9} "
           f"{'damping_ratio':>13} {'± std':>9} {'amplitude_m':>11} {'snr':>8}  file"]
    for r in rows:
        out.append(f"  {r['tension_N']:>9g}  {str(r['sensor']):<10} {r['mode']:>4} "
                   f"{r['frequency_Hz']:>12.6g} {r['uncertainty_Hz']:>9.2g} {r['damping_ratio']:>13.4g} "
                   f"{r['damping_ratio_std']:>9.2g} {r['amplitude']:>11.3g} {r['snr']:>8.3g}  {r['source']}")
    return "\n".join(out) + "\n"


@click.command("frequencies")
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--manifest", type=click.Path(dir_okay=False), default=None,
              help="TOML manifest: [[specimen]] entries with file and tension_N.")
@click.option("--tension-N", "tension_N", type=float, multiple=True,
              help="Span force in N (once for all files, or once per file).")
@click.option("--modes", "n_modes", type=click.IntRange(min=1), default=None,
              help="Report span modes 1..N (default: every mode above the noise floor).")
@click.option("--fmin", type=float, default=None, help="Lowest frequency reported, Hz (default 1.5/T).")
@click.option("--fmax", type=float, default=None,
              help="Highest frequency reported, Hz (default 0.45 x sampling rate).")
@click.option("--numbering", type=click.Choice(["model", "harmonic", "rank"]), default=None,
              help="Mode numbers, pooled over the sensors of a file (the same frequency, the same "
                   "number; a missing mode leaves a gap). model: the nearest mode of the config's "
                   "span, equation (11), within 10 % (default with --config or --set; a peak "
                   "farther from every mode is not reported, with a warning); harmonic: the "
                   "harmonic order of a string-like span, f_k^2 = a k^2 + b k^4, within 0.15 of "
                   "the order spacing (default otherwise; falls back to rank with a warning); "
                   "rank: 1, 2, 3 in frequency order (a missing mode shifts the numbers above it).")
@click.option("--sensor", "sensors", multiple=True, metavar="NAME",
              help="Use only these sensors (disp_<NAME>_m columns; repeatable). Default: all.")
@click.option("--t-start", "t_start", type=float, default=None, metavar="S",
              help="Analyse from this time (s) on: where the free response starts, if the record "
                   "has a pre-trigger or a held span before release.")
@click.option("--false-alarm", "p_false_alarm", type=click.FloatRange(1e-9, 0.5), default=0.01,
              show_default=True, help="Probability that noise alone puts a peak above the threshold.")
@config_options
@output_options
@guarded
def command(files, manifest, tension_N, n_modes, fmin, fmax, numbering, sensors, t_start, p_false_alarm,
            config_path, overrides, fmt, store_path, plot_path):
    """Natural frequencies of the span from free-response time series (time_s,disp_<sensor>_m...).

    FILES are span free responses; '-' reads standard input. Each file is one tension, from
    --tension-N or a --manifest entry (tension_N). Per sensor: spectrum peaks above the noise floor,
    refined by ESPRIT and a damped-sinusoid least-squares fit. `--format csv` prints the
    frequencies table that `beltid fit-ei -` reads:

    \b
    tension_N,sensor,mode,frequency_Hz,uncertainty_Hz
    """
    from beltid import api
    from beltid.cli.options import finish
    plot_spectrum = lazy_plotter("beltid.report.plot_spectrum", "plot_spectrum")
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    result = api.frequencies(list(files), tension_N=tension_N, manifest=manifest, n_modes=n_modes,
                             fmin=fmin, fmax=fmax, numbering=numbering, sensors=sensors,
                             t_start=t_start, p_false_alarm=p_false_alarm, config=config_path,
                             set=overrides)
    records, provenance = result.artifacts["records"], result.input_files
    rows = result.extra["frequencies"]
    stdout = None
    if fmt == "csv":
        stdout = frequencies_csv(rows)
    elif fmt == "table":
        stdout = frequencies_text(rows, result.message)

    def plotter(_res, path):
        many = len(records) > 1
        spectra = {(f"{src}: sensor {name}" if many else name): sp
                   for _, src, ex in records for name, sp in ex.spectra.items()}
        plot_spectrum(spectra, path, title="span free responses: spectra and natural frequencies"
                      if many else f"{records[0][1]} at {records[0][0]:g} N")

    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plotter,
           argv=["beltid"] + sys.argv[1:], input_files=provenance, started_utc=started,
           stdout_data=stdout)
