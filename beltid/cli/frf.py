"""``beltid frf``: FRF table (docs/data.md §3) from force/response time series by H1/H2, or from UFF 58."""

from __future__ import annotations

import json
import sys
import warnings as _warnings
from pathlib import Path

import click

from beltid.cli.options import check_plot_path, finish, guarded
from beltid.errors import InputError

_UFF_EXT = (".uff", ".unv")


def _fmt_num(x) -> str:
    return repr(float(x))


def frf_table_csv(frfs, *, with_tension: bool, with_sensor: bool, with_coherence: bool,
                  with_band: bool = False) -> str:
    """The frf table ``frequency_Hz,re,im[,tension_N][,sensor][,coherence][,force_band][,window]``
    (receptance, m/N; ``force_band`` 1 on the lines inside the force spectrum's band; ``window``
    the Welch analysis window, where known)."""
    with_window = any(getattr(fr, "window", None) for fr in frfs)
    cols = ["frequency_Hz", "re", "im"]
    if with_tension:
        cols.append("tension_N")
    if with_sensor:
        cols.append("sensor")
    if with_coherence:
        cols.append("coherence")
    if with_band:
        cols.append("force_band")
    if with_window:
        cols.append("window")
    lines = [",".join(cols)]
    for fr in frfs:
        band = fr.force_band_Hz
        for i in range(len(fr.frequency_Hz)):
            row = [_fmt_num(fr.frequency_Hz[i]), _fmt_num(fr.H[i].real), _fmt_num(fr.H[i].imag)]
            if with_tension:
                row.append("" if fr.tension_N is None else f"{fr.tension_N:g}")
            if with_sensor:
                row.append(str(fr.sensor or ""))
            if with_coherence:
                row.append("" if fr.coherence is None else _fmt_num(fr.coherence[i]))
            if with_band:
                inside = band is None or band[0] <= fr.frequency_Hz[i] <= band[1]
                row.append("1" if inside else "0")
            if with_window:
                row.append(str(fr.window or ""))
            lines.append(",".join(row))
    return "\n".join(lines) + "\n"


def _as_receptance(frf):
    """The FRF as receptance (m/N), docs/data.md's frf table; lines at 0 Hz are dropped if needed."""
    import numpy as np

    from beltid.signal.circle_fit import convert_frf
    from beltid.io.types import FRF

    if frf.kind == "receptance":
        return frf
    f = np.asarray(frf.frequency_Hz, float)
    keep = f > 0
    H = convert_frf(f[keep], np.asarray(frf.H)[keep], frf.kind, "receptance")
    coh = None if frf.coherence is None else np.asarray(frf.coherence)[keep]
    return FRF(f[keep], H, "receptance", frf.tension_N, frf.sensor, coh, frf.source,
               dict(frf.provenance), force_band_Hz=frf.force_band_Hz, window=frf.window)


def frf_result(frfs, *, source, settings, warnings=(), input_files=()):
    """The run of ``beltid frf`` as a :class:`~beltid.result.FitResult` for the result store:
    one ``series`` entry per FRF (frequency_Hz, H in m/N, coherence), the Welch settings and a
    summary per FRF in ``extra``. No parameters and no residual table: nothing is fitted."""
    import numpy as np

    from beltid.result import FitResult

    series, summary = {}, []
    for k, fr in enumerate(frfs):
        f, H = np.asarray(fr.frequency_Hz, float), np.asarray(fr.H, complex)
        ser = {"frequency_Hz": f, "H": H, "_units": {"frequency_Hz": "Hz", "H": "m/N"}}
        if fr.coherence is not None:
            ser["coherence"] = np.asarray(fr.coherence, float)
            ser["_units"]["coherence"] = "1"
        series[f"frf_{k}_{fr.sensor or 'response'}"] = ser
        i = int(np.argmax(np.abs(H))) if H.size else 0
        summary.append({"tension_N": fr.tension_N, "sensor": fr.sensor, "kind": fr.kind,
                        "unit": "m/N", "lines": int(f.size),
                        "peak_Hz": float(f[i]) if f.size else None,
                        "coherence_median": (None if fr.coherence is None
                                             else float(np.median(fr.coherence))),
                        "force_band_Hz": (None if fr.force_band_Hz is None
                                          else [float(v) for v in fr.force_band_Hz])})
    model = settings.get("estimator", "uff") if settings else "uff"
    return FitResult(command="frf", model=model, series=series, warnings=list(warnings),
                     message=f"{len(frfs)} FRF(s) from {source}",
                     extra={"source": str(source), "settings": dict(settings or {}),
                            "frfs": summary},
                     input_files=list(input_files))


@click.command("frf")
@click.argument("source", type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--tension-N", "tension_N", type=float, default=None,
              help="Span tension in N, written to the tension_N column.")
@click.option("--sensor", "sensors", multiple=True, metavar="NAME",
              help="Only these sensors (disp_<NAME>_m columns); repeatable. Default: all.")
@click.option("--sensor-from-columns", is_flag=True, hidden=True,
              help="Accepted for compatibility: the sensor column is always written when the "
                   "FRFs have sensor names.")
@click.option("--segment-s", type=float, default=None,
              help="Welch segment length in s; the line spacing is 1/segment. "
                   "Default: 10 segments over the record.")
@click.option("--overlap", type=float, default=0.5, show_default=True,
              help="Fractional overlap of the segments, in [0, 1).")
@click.option("--window", default="hann", show_default=True,
              help="Window (any scipy.signal.get_window name, e.g. hann, hamming, boxcar).")
@click.option("--estimator", type=click.Choice(["h1", "h2"]), default="h1", show_default=True,
              help="h1 = S_fx/S_ff (noise on the response), h2 = S_xx/S_xf (noise on the force).")
@click.option("--fmax", "f_max_Hz", type=float, default=None,
              help="Drop lines above this frequency (Hz).")
@click.option("--f-max-Hz", "f_max_Hz_alias", type=float, default=None, hidden=True,
              help="Old name of --fmax.")
@click.option("-o", "--output", "output", type=click.Path(dir_okay=False), default=None,
              help="Write the FRF table to this file instead of standard output "
                   "(.uff/.unv: UFF dataset 58).")
@click.option("--format", "fmt", type=click.Choice(["csv", "json", "table"]), default="csv",
              show_default=True,
              help="Output on standard output. The default is csv (unlike the fitting commands, "
                   "whose default is table), because the FRF table is this command's data "
                   "product, the input of `beltid circle-fit -`; json: the FRFs as arrays; "
                   "table: a one-line summary per FRF.")
@click.option("--store", "store_path", type=click.Path(dir_okay=False), default=None,
              help="Append this run (the FRFs, coherence and Welch settings) to an HDF5 result "
                   "store.")
@click.option("--plot", "plot_path", type=click.Path(dir_okay=False), default=None,
              help="Write magnitude/phase/coherence (PNG, PDF or SVG by extension).")
@guarded
def command(source, tension_N, sensors, sensor_from_columns, segment_s, overlap, window,
            estimator, f_max_Hz, f_max_Hz_alias, output, fmt, store_path, plot_path):
    """FRF table (frequency_Hz,re,im[,tension_N,sensor,coherence]; receptance in m/N) from a
    force/response time series (time_s,force_N,disp_<sensor>_m...; velocity vel_<s>_m_s and
    acceleration acc_<s>_m_s2 channels are converted), by Welch-averaged H1 = S_fx/S_ff (or H2),
    with the coherence. A .uff/.unv file (dataset 58) is converted instead. '-' reads stdin.
    The sensor column is written whenever the FRFs have sensor names (from disp_<sensor>_m, or
    the UFF file), also for a single sensor, so that circle-fit reports it.
    """
    import numpy as np

    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    if f_max_Hz_alias is not None:
        if f_max_Hz is not None and f_max_Hz != f_max_Hz_alias:
            raise InputError(f"--fmax {f_max_Hz:g} and its old name --f-max-Hz {f_max_Hz_alias:g} "
                             "disagree: give one", column="--fmax")
        f_max_Hz = f_max_Hz_alias
    if output:
        folder = Path(output).parent
        if not folder.is_dir():
            raise InputError("folder of the output file does not exist", path=output,
                             column="--output")
    is_uff = str(source).lower().endswith(_UFF_EXT)
    info = {}
    with _warnings.catch_warnings(record=True) as caught:
        _warnings.simplefilter("always")
        if is_uff:
            from beltid.io.uff import read_uff

            frfs = read_uff(source)
            if sensors:
                frfs = [fr for fr in frfs if fr.sensor in sensors]
                if not frfs:
                    raise InputError(f"no FRF for sensor(s) {', '.join(sensors)}", path=source)
            if tension_N is not None:
                for fr in frfs:
                    if fr.tension_N is None:
                        fr.tension_N = tension_N
            click.echo(f"beltid: read {len(frfs)} FRF(s) from {source}", err=True)
        else:
            from beltid import api

            est = api.frf(source, tension_N=tension_N, sensors=list(sensors) or None,
                          estimator=estimator, segment_s=segment_s, overlap=overlap,
                          window=window, f_max_Hz=f_max_Hz)
            frfs, info = est.artifacts["frfs"], dict(est.extra["welch"])
            st = est.artifacts["welch"]
            click.echo(f"beltid: {estimator.upper()} of {len(frfs)} sensor(s): {st.n_segments} "
                       f"segments of {st.segment_s:.4g} s ({window} window, "
                       f"{100 * st.overlap:.0f} % overlap), line spacing {st.df_Hz:.4g} Hz, "
                       f"{st.n_effective:.1f} effective averages", err=True)
    frfs = [_as_receptance(fr) for fr in frfs]
    from beltid.io.types import frf_provenance

    provenance = frf_provenance(frfs)
    result = frf_result(frfs, source=source, settings=info,
                        warnings=[str(w.message) for w in caught], input_files=provenance)

    with_t = any(fr.tension_N is not None for fr in frfs)
    with_s = any(fr.sensor for fr in frfs)
    with_c = any(fr.coherence is not None for fr in frfs)
    with_b = any(fr.force_band_Hz is not None for fr in frfs)
    to_uff = bool(output) and str(output).lower().endswith(_UFF_EXT)
    table = None if to_uff else frf_table_csv(frfs, with_tension=with_t, with_sensor=with_s,
                                              with_coherence=with_c, with_band=with_b)
    from beltid.signal.h1 import FORCE_BAND_DB

    for fr in frfs:
        if fr.force_band_Hz is not None:
            click.echo(f"beltid: {fr.label}: force spectrum band {fr.force_band_Hz[0]:.4g} to "
                       f"{fr.force_band_Hz[1]:.4g} Hz (within {FORCE_BAND_DB:g} dB of its "
                       "plateau; column force_band)", err=True)
    if fmt == "csv":
        stdout = "" if output else table
    elif fmt == "json":
        doc = {"command": "frf", "source": str(source), "settings": info, "frfs": [
            {"tension_N": fr.tension_N, "sensor": fr.sensor, "kind": fr.kind, "unit": "m/N",
             "frequency_Hz": np.asarray(fr.frequency_Hz).tolist(),
             "re": np.asarray(fr.H).real.tolist(), "im": np.asarray(fr.H).imag.tolist(),
             "coherence": None if fr.coherence is None else np.asarray(fr.coherence).tolist(),
             "force_band_Hz": None if fr.force_band_Hz is None else list(fr.force_band_Hz)}
            for fr in frfs]}
        stdout = json.dumps(doc, indent=1) + "\n"
    else:
        out = [f"frf: {len(frfs)} FRF(s) from {source}"]
        if info:
            out.append(f"  {info['estimator'].upper()}, {info['n_segments']} segments of "
                       f"{info['segment_s']:.4g} s, {info['window']} window, overlap "
                       f"{info['overlap']:.2f}, line spacing {info['df_Hz']:.4g} Hz")
        out.append(f"  {'tension_N':>9}  {'sensor':<10} {'lines':>6} {'f_min_Hz':>9} "
                   f"{'f_max_Hz':>9} {'peak_Hz':>9} {'|H|max_m/N':>11} {'coh_median':>10}")
        for fr in frfs:
            mag = np.abs(fr.H)
            i = int(np.argmax(mag))
            coh = "-" if fr.coherence is None else f"{np.median(fr.coherence):.3f}"
            out.append(f"  {('-' if fr.tension_N is None else f'{fr.tension_N:g}'):>9}  "
                       f"{str(fr.sensor or '-'):<10} {len(fr.frequency_Hz):>6} "
                       f"{fr.frequency_Hz.min():>9.4g} {fr.frequency_Hz.max():>9.4g} "
                       f"{fr.frequency_Hz[i]:>9.5g} {mag[i]:>11.4g} {coh:>10}")
        stdout = "\n".join(out) + "\n"

    def plotter(_res, path):
        from beltid.report.plot_frf import plot_frf

        plot_frf(frfs, path, title=str(source))

    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plotter,
           argv=["beltid"] + sys.argv[1:], input_files=provenance, started_utc=started,
           stdout_data=stdout)
    if to_uff:
        from beltid.io.uff import write_uff

        write_uff(output, frfs)
        click.echo(f"beltid: wrote {len(frfs)} FRF(s) to {output}", err=True)
    elif output:
        try:
            with open(output, "w", encoding="utf-8", newline="") as fh:
                fh.write(table)
        except OSError as exc:
            raise InputError(f"cannot be written ({exc.strerror})", path=output) from exc
        click.echo(f"beltid: wrote the FRF table to {output}", err=True)
    sys.stdout.flush()
