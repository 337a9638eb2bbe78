"""``beltid fit-longitudinal``: EA and cA from belt–weight free decays or a modal table."""

from __future__ import annotations

import sys

import click

from beltid.cli.options import check_plot_path, common_options, finish, guarded, per_file
from beltid.errors import ConvergenceError, InputError

TWO_PI = 6.283185307179586


@click.command("fit-longitudinal")
@click.argument("files", nargs=-1, type=click.Path(dir_okay=False, allow_dash=True))
@click.option("--manifest", type=click.Path(dir_okay=False), default=None,
              help="TOML manifest listing decay files with length_m and mass_kg per specimen.")
@click.option("--length-m", "length_m", type=float, multiple=True,
              help="Free specimen length in m (once for all files, or once per file).")
@click.option("--mass-kg", "mass_kg", type=float, multiple=True,
              help="Weight in kg (once for all files, or once per file).")
@click.option("--diagnose", is_flag=True,
              help="Refit with each candidate effect added and rank them (docs/model.md §5).")
@click.option("--ribs", type=int, default=None, help="Number of ribs (default: from the manifest, "
              "the modal table or the config).")
@common_options
@guarded
def command(files, manifest, length_m, mass_kg, diagnose, ribs, config_path, overrides, effects, fmt,
            store_path, plot_path):
    """Fit EA (N/rib) and cA (N s/rib) by equation (10) from belt–weight free decays.

    FILES are decay time series (time_s + displacement_m | velocity_m_s | acceleration_m_s2)
    or modal tables (length_m,mass_kg,frequency_Hz,damping_ratio[,ribs]); '-' reads stdin.
    """
    # heavy imports (scipy.signal, pandas, h5py) here, so that `beltid --help` starts fast
    from beltid.effects import resolve_effects
    from beltid.signal.decay import fit_decay
    from beltid.identify.longitudinal import SpecimenObs, fit_longitudinal
    from beltid.io import detect_kind, load_config, read_csv, read_decay, read_manifest, read_modal
    from beltid.report.plot_longitudinal import plot_longitudinal
    from beltid.store import utc_now

    started = utc_now()
    check_plot_path(plot_path)
    cfg = load_config(config_path, overrides)
    eff = resolve_effects("belt-weight", effects, cfg.get("effects"))
    entries = []  # (path, length, mass)
    if manifest:
        top, specs = read_manifest(manifest)
        if ribs is None and "ribs" in top:
            ribs = top["ribs"]
        entries += [(s.file, s.length_m, s.mass_kg) for s in specs]
    if files:
        Ls, ms = per_file(length_m, len(files), "--length-m"), per_file(mass_kg, len(files), "--mass-kg")
        entries += list(zip(files, Ls, ms))
    elif length_m or mass_kg:
        if not manifest:
            raise InputError("--length-m/--mass-kg given but no decay files", column="FILES")
    if not entries:
        raise InputError("no input: give decay CSV files, a modal table or --manifest", column="FILES")
    if sum(1 for e in entries if e[0] == "-") > 1:
        raise InputError("standard input '-' can be read only once", column="FILES")

    specimens, provenance, warnings = [], [], []
    table_ribs = set()
    for path, L, m in entries:
        tb = read_csv(path)
        kind = detect_kind(tb)
        provenance.append(tb.provenance)
        if kind == "modal":
            mt = read_modal(path, table=tb)
            if mt.ribs is not None:
                table_ribs.update(int(r) for r in mt.ribs)
            for i in range(len(mt.length_m)):
                specimens.append(SpecimenObs(
                    f"{tb.source}:{tb.lines[i]}", float(mt.length_m[i]), float(mt.mass_kg[i]),
                    float(mt.frequency_Hz[i]) * TWO_PI, float(mt.damping_ratio[i])))
        elif kind == "decay":
            if L is None or m is None:
                raise InputError("a decay file needs the specimen's --length-m and --mass-kg "
                                 "(or a --manifest entry with length_m and mass_kg)", path=tb.source)
            if L <= 0 or m <= 0:
                raise InputError(f"--length-m {L:g} and --mass-kg {m:g} must be positive", path=tb.source)
            d = read_decay(path, length_m=L, mass_kg=m, table=tb)
            fit = fit_decay(d.time_s, d.signal, source=tb.source)
            if not fit.success:
                raise ConvergenceError(f"decay fit of '{tb.source}': {fit.message}")
            warnings += fit.warnings
            specimens.append(SpecimenObs(tb.source, L, m, fit.omega0, fit.delta, fit.omega0_std,
                                         fit.delta_std, fit.cov_omega0_delta, fit))
        else:
            raise InputError(f"is neither a decay time series (time_s + displacement_m | velocity_m_s "
                             f"| acceleration_m_s2) nor a modal table (length_m,mass_kg,frequency_Hz,"
                             f"damping_ratio); columns: {', '.join(tb.columns)}", path=tb.source)
    if ribs is None:
        if len(table_ribs) > 1:
            raise InputError(f"modal tables disagree on the number of ribs ({sorted(table_ribs)}); "
                             "give --ribs", column="ribs")
        ribs = table_ribs.pop() if table_ribs else cfg["belt"]["ribs"]
    elif table_ribs and table_ribs != {ribs}:
        raise InputError(f"--ribs {ribs} disagrees with the modal table's ribs {sorted(table_ribs)}",
                         column="ribs")
    if ribs < 1:
        raise InputError(f"--ribs must be a positive integer, got {ribs}", column="--ribs")
    result = fit_longitudinal(specimens, ribs, eff, input_files=provenance, config_text=cfg.text)
    if diagnose:
        from beltid.identify.diagnose import candidates_for, rank_effects

        result.extra["diagnosis"] = rank_effects(
            lambda e: fit_longitudinal(specimens, ribs, e), result, eff,
            candidates_for("belt-weight"), result.n_points)
        click.echo("beltid: " + result.extra["diagnosis"]["verdict"], err=True)
    result.warnings = warnings + result.warnings
    finish(result, fmt=fmt, store_path=store_path, plot_path=plot_path, plotter=plot_longitudinal,
           argv=["beltid"] + sys.argv[1:], config_text=cfg.text, input_files=provenance,
           started_utc=started)
