"""``shellgrip sweep``: design-space sweeps (run, status, map, export).

Run JSON fields: store, total, skipped, computed, failed, unavailable, retried,
interrupted, wall_s, executor, workers, counts {status, regime}, timings {solver: {n,
total_s, mean_s, median_s, p90_s, min_s, max_s}}, screen (with --screen: uncertain,
random, sent_to_3d, meshes {equator nodes or "default": designs}, shell_computed,
shell_failed, shell_available, agreement (see
shellgrip.sweep.screen.screen_agreement), message) and map (with --map).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import typer

from shellgrip.cli.common import clean_errors, echo, emit_json

sweep_app = typer.Typer(help="Design-space sweeps: the regime map over hbar and tbar "
                             "(SPEC section 5).", no_args_is_help=True)


def _summary_table(report: dict, to_stderr: bool) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(stderr=to_stderr)
    t = Table(title=f"sweep store {report['store']}")
    t.add_column("status")
    t.add_column("cases", justify="right")
    for k, v in report["counts"]["status"].items():
        if v:
            t.add_row(k, str(v))
    console.print(t)
    for solver, regs in report["counts"]["regime"].items():
        r = Table(title=f"regimes ({solver}{' screen' if solver == 'axisym' else ''})")
        r.add_column("regime")
        r.add_column("designs", justify="right")
        for name, n in sorted(regs.items(), key=lambda kv: str(kv[0])):
            r.add_row(str(name), str(n))
        console.print(r)
    for solver, tm in report.get("timings", {}).items():
        console.print(f"{solver}: {tm['n']} cases, per case mean {tm['mean_s']:.2f} s, "
                      f"median {tm['median_s']:.2f} s, p90 {tm['p90_s']:.2f} s, "
                      f"max {tm['max_s']:.2f} s, total compute {tm['total_s']:.1f} s")
    if "wall_s" in report:
        console.print(f"this run: {report['computed']} computed, {report['failed']} failed, "
                      f"{report['unavailable']} unavailable, {report['skipped']} already "
                      f"stored, wall {report['wall_s']:.1f} s on {report['workers']} "
                      f"{report['executor']} worker(s)"
                      + (" -- INTERRUPTED" if report.get("interrupted") else ""))


def build_definition(*, config, grid, hbar, tbar, spacing, designs, solver, mesh, to, dv_step,
                     dc_threshold, cf_threshold, uncertain_margin, cf_at: str | None = None,
                     cf_at_fallback: str | None = None, stop_when_decided: bool | None = None):
    """Sweep definition from a TOML file and flags (flags override the file).  ``cf_at``
    (the flag; 3D sweeps only, ValueError otherwise; None: the file's, else
    ``cf_at_fallback``, else "max"): "max" goes into the 3D settings' options
    (``Deflate3DOptions.cf_at``); "end" adds nothing, so the cases keep the keys of the
    stores made before session 22 (a 3D case whose options name no cf_at reads at the
    end, :func:`shellgrip.sweep.cases.shell_case`).  ``stop_when_decided`` (the flag; 3D
    sweeps only; None: the file's, else off): on goes into the options
    (``Deflate3DOptions.stop_when_decided``), off adds nothing (the keys of every case
    made before the option)."""
    from shellgrip.sweep.definition import (
        HBAR_RANGE,
        TBAR_RANGE,
        SweepSettings,
        grid_sweep,
        list_sweep,
        load_toml,
        parse_grid,
        parse_range,
    )

    cfg = load_toml(config) if config else {"grid": None, "designs": None, "settings": {}}
    settings = dict(cfg["settings"])
    for name, val in (("solver", solver), ("mesh", mesh), ("to", to), ("dv_step", dv_step),
                      ("dc_threshold", dc_threshold), ("cf_threshold", cf_threshold),
                      ("uncertain_margin", uncertain_margin)):
        if val is not None:
            settings[name] = val
    if settings.get("solver") == "shell":
        opts = dict(settings.get("options", {}))
        from shellgrip.analysis.regimes import DEFAULT_CF_AT

        settings["options"] = shell_options(
            opts, cf_at or opts.get("cf_at") or cf_at_fallback or DEFAULT_CF_AT,
            stop_when_decided if stop_when_decided is not None
            else bool(opts.get("stop_when_decided", False)))
    elif cf_at is not None:
        raise ValueError("--cf-at is only for 3D cases: with --solver shell or --screen (the "
                         "axisymmetric path has no ovalisation)")
    elif stop_when_decided:
        raise ValueError("--stop-when-decided is only for 3D cases: with --solver shell or "
                         "--screen")
    s = SweepSettings.from_dict(settings)
    if designs:
        pairs = []
        for d in designs:
            try:
                h, t = (float(x) for x in d.split(","))
            except ValueError:
                raise ValueError(f"--design expects HBAR,TBAR (e.g. 0.05,0.04), got {d!r}") \
                    from None
            pairs.append((h, t))
        return list_sweep(pairs, s)
    if cfg["designs"] is not None and not any((grid, hbar, tbar)):
        return list_sweep(cfg["designs"], s)
    g = cfg["grid"] or {}
    shape = parse_grid(grid or g.get("shape", "16x20"))
    hr = parse_range(hbar, "--hbar") if hbar else (
        parse_range(g["hbar"], "[grid] hbar") if "hbar" in g else HBAR_RANGE)
    tr = parse_range(tbar, "--tbar") if tbar else (
        parse_range(g["tbar"], "[grid] tbar") if "tbar" in g else TBAR_RANGE)
    return grid_sweep(hr, tr, shape, spacing or g.get("spacing", "lin"), s)


def shell_options(options: dict, cf_at: str, stop_when_decided: bool) -> dict:
    """3D case options ``options`` with the ovalisation reading and the early end set:
    ``cf_at`` present only when it is not "end" and ``stop_when_decided`` only when on,
    so the cases made before either option existed keep their keys (a 3D case whose
    options name neither reads at the end and runs the full stroke)."""
    out = {k: v for k, v in options.items() if k not in ("cf_at", "stop_when_decided")}
    if cf_at != "end":
        out["cf_at"] = cf_at
    if stop_when_decided:
        out["stop_when_decided"] = True
    return out


def stored_shell_option(store: Path, name: str, absent):
    """The value of the 3D option ``name`` that every 3D row already in ``store`` shares
    (a row whose options do not name it counts as ``absent``), else None (no store, no 3D
    rows, or rows that differ): a rerun without the flag keeps the store's keys."""
    from shellgrip.sweep.store import SweepStore

    if not Path(store).exists():
        return None
    with SweepStore(store, readonly=True) as st:
        found = {json.dumps(json.loads(r["settings"]).get("options", {}).get(name, absent))
                 for r in st.rows(solver="shell")}
    return json.loads(found.pop()) if len(found) == 1 else None


def stored_cf_at(store: Path) -> str | None:
    """The ovalisation reading ("end" or "max") of the 3D rows already in ``store`` when
    they all share one (a 3D case whose options name no cf_at reads at the end), else
    None: a rerun on a store made before "max" became the default keeps its keys."""
    return stored_shell_option(store, "cf_at", "end")


def register(app: typer.Typer) -> None:
    app.add_typer(sweep_app, name="sweep")


@sweep_app.command("run")
@clean_errors
def run_cmd(
    grid: str = typer.Option(None, help="grid size NHxNT: NH values of hbar, NT of tbar "
                                        "[default 16x20]."),
    hbar: str = typer.Option(None, help="hbar range LO:HI [default 0.005:0.1]."),
    tbar: str = typer.Option(None, help="tbar range LO:HI [default 0.005:0.1]."),
    spacing: str = typer.Option(None, help="grid spacing: lin or log [default lin]."),
    design: list[str] = typer.Option(None, "--design",
                                     help="explicit design HBAR,TBAR (repeatable; replaces "
                                          "the grid)."),
    store: Path = typer.Option(Path("sweep.sqlite"), help="SQLite store (created if missing)."),
    workers: int = typer.Option(None, help="local worker processes [default: core count]."),
    scheduler: str = typer.Option(None, help="Dask scheduler, e.g. tcp://HOST:8786 "
                                             "(needs shellgrip[cluster])."),
    screen: bool = typer.Option(False, help="screen with the axisymmetric solver, then run "
                                            "3D for the designs the screen calls uncertain."),
    solver: str = typer.Option(None, help="axisym (screen) or shell (3D) [default axisym]."),
    mesh: int = typer.Option(None, help="solver mesh size (solver default if omitted)."),
    shell_mesh: int = typer.Option(None, help="with --screen: 3D equator nodes (a multiple of "
                                              "4) for the uncertain designs [default: the 3D "
                                              "default mesh, 32]."),
    resolve_mode: bool = typer.Option(True, help="with --screen: a design whose screened "
                                                 "bifurcation mode n needs more than "
                                                 "--shell-mesh gets 6 n equator nodes "
                                                 "(rounded up to a multiple of 4; at least "
                                                 "44 for n >= 3), up to --max-shell-mesh."),
    max_shell_mesh: int = typer.Option(48, help="with --screen: the finest 3D mesh "
                                                "--resolve-mode chooses (a multiple of 4)."),
    check_random: int = typer.Option(0, help="with --screen: also run this many randomly "
                                             "drawn screened designs in 3D, to measure the "
                                             "screen's accuracy."),
    seed: int = typer.Option(0, help="random seed of --check-random."),
    to: float = typer.Option(None, help="deflation stroke |dVbar| [default 0.84]."),
    dv_step: float = typer.Option(None, help="dVbar step for M_DC [default 0.01]."),
    dc_threshold: float = typer.Option(None, help="M_DC threshold [default 0.15]."),
    cf_threshold: float = typer.Option(None, help="M_CF threshold [default 0.10]."),
    uncertain_margin: float = typer.Option(None, help="screen certainty below which a "
                                                      "design is uncertain [default 0.25]."),
    cf_at: str = typer.Option(None, help="3D: the ovalisation that decides constructive / "
                                         "film deformation: max (M_CF_max over the "
                                         "stroke) or end (M_CF at the end of the stroke) "
                                         "[default: the reading of the 3D rows already in "
                                         "--store, else max]."),
    stop_when_decided: bool = typer.Option(
        None, "--stop-when-decided/--full-stroke",
        help="3D: end a run once its class cannot change (M_DC past its threshold and the "
             "snap over: destructive), or run every stroke to the end [default: what the "
             "3D rows already in --store do, else --full-stroke]."),
    config: Path = typer.Option(None, help="TOML sweep file ([grid] or designs, [settings]); "
                                           "flags override it."),
    resume: bool = typer.Option(False, help="continue the sweep recorded in --store (its "
                                            "own definition; no other flags needed)."),
    retry_failed: bool = typer.Option(False, help="also recompute cases that failed before."),
    map_png: Path = typer.Option(None, "--map", help="draw the regime map to this PNG after "
                                                     "the run."),
    progress: bool = typer.Option(True, help="progress bar on a TTY."),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
):
    """Run (or resume) a sweep; only cases missing from the store are computed."""
    from shellgrip.sweep.definition import SweepDefinition
    from shellgrip.sweep.executors import run_sweep
    from shellgrip.sweep.store import SweepStore

    if spacing is not None and spacing not in ("lin", "log"):
        raise typer.BadParameter(f"expected lin or log, got {spacing!r}", param_hint="--spacing")
    if solver is not None and solver not in ("axisym", "shell"):
        raise typer.BadParameter(f"expected axisym or shell, got {solver!r}",
                                 param_hint="--solver")
    if shell_mesh is not None and (shell_mesh < 8 or shell_mesh % 4):
        raise typer.BadParameter(f"expected a multiple of 4 >= 8, got {shell_mesh}",
                                 param_hint="--shell-mesh")
    if max_shell_mesh < 8 or max_shell_mesh % 4:
        raise typer.BadParameter(f"expected a multiple of 4 >= 8, got {max_shell_mesh}",
                                 param_hint="--max-shell-mesh")
    if check_random < 0:
        raise typer.BadParameter(f"expected an integer >= 0, got {check_random}",
                                 param_hint="--check-random")
    if check_random and not screen:
        raise typer.BadParameter("only with --screen", param_hint="--check-random")
    from shellgrip.analysis.regimes import CF_AT, DEFAULT_CF_AT

    if cf_at is not None and cf_at not in CF_AT:
        raise typer.BadParameter(f"expected end or max, got {cf_at!r}", param_hint="--cf-at")
    if resume and cf_at is not None and not screen:
        raise typer.BadParameter("a resumed sweep keeps its stored settings (its 3D cases "
                                 "carry their own cf_at)", param_hint="--cf-at")
    if resume and stop_when_decided is not None and not screen:
        raise typer.BadParameter("a resumed sweep keeps its stored settings",
                                 param_hint="--stop-when-decided")
    stored = stored_cf_at(store)  # without --cf-at a rerun keeps the store's own reading
    if stop_when_decided is None:  # and without the flag, the store's own stroke
        stop_when_decided = bool(stored_shell_option(store, "stop_when_decided", False))
    if resume:
        if not store.exists():
            raise ValueError(f"--resume: store {store} does not exist")
        with SweepStore(store, readonly=True) as st:
            d = st.get_meta("definition")
        if d is None:
            raise ValueError(f"--resume: store {store} records no sweep definition")
        defn = SweepDefinition.from_dict(d)
    else:
        defn = build_definition(config=config, grid=grid, hbar=hbar, tbar=tbar,
                                spacing=spacing, designs=design, solver=solver, mesh=mesh,
                                to=to, dv_step=dv_step, dc_threshold=dc_threshold,
                                cf_threshold=cf_threshold, uncertain_margin=uncertain_margin,
                                cf_at=None if screen else cf_at, cf_at_fallback=stored,
                                stop_when_decided=None if screen else stop_when_decided)
    if screen and cf_at is None:
        cf_at = stored or DEFAULT_CF_AT
    log = (lambda m: echo(m, quiet=True)) if json_out else echo
    rep = run_sweep(defn, store, workers=workers, scheduler=scheduler,
                    retry_failed=retry_failed, progress=progress, log=log)
    out = dataclasses.asdict(rep)
    if screen and not rep.interrupted:
        out["screen"] = run_screen_stage(defn, store, workers=workers, scheduler=scheduler,
                                         progress=progress, log=log, shell_mesh=shell_mesh,
                                         check_random=check_random, seed=seed,
                                         resolve_mode=resolve_mode,
                                         max_shell_mesh=max_shell_mesh, cf_at=cf_at,
                                         stop_when_decided=stop_when_decided)
        with SweepStore(store, readonly=True) as st:
            out["counts"], out["timings"] = st.counts(), st.timings()
    if map_png:
        from shellgrip.sweep.regime_map import plot_regime_map

        out["map"] = plot_regime_map(store, map_png)
    if json_out:
        emit_json(out)
    else:
        _summary_table(out, to_stderr=False)
        if screen:
            echo(out.get("screen", {}).get("message", ""))
        if map_png:
            echo(f"map: {map_png}")
    if rep.interrupted:
        raise typer.Exit(130)


def run_screen_stage(defn, store, *, workers=None, scheduler=None, progress=None, log=None,
                     shell_mesh: int | None = None, check_random: int = 0, seed: int = 0,
                     resolve_mode: bool = True, max_shell_mesh: int | None = None,
                     cf_at: str | None = None, stop_when_decided: bool = False):
    """3D runs for the designs the axisymmetric screen of ``defn`` marked uncertain
    (``shell_mesh``: their equator nodes; None: the 3D default mesh), then for
    ``check_random`` designs drawn at random (``seed``) from all screened designs, to
    measure the screen's accuracy (the draw is recorded in the store's ``screen_check``
    meta entry; designs already run in 3D are not run again).

    With ``resolve_mode`` a design whose screen found a first bifurcation mode n that
    ``shell_mesh`` cannot represent gets a finer mesh, 4 n equator nodes up to
    ``max_shell_mesh`` (:func:`shellgrip.sweep.screen.resolving_mesh`); a 3D run that
    cannot form the screen's mode is no check of the screen.  ``cf_at``: which ovalisation
    classifies the 3D runs (``Deflate3DOptions.cf_at``; None: its default; "end" keeps the
    case keys of the stores made before session 22); ``stop_when_decided``: the 3D runs
    end once their class is decided (``Deflate3DOptions.stop_when_decided``).

    The 3D runs go uncertain designs first, finest mesh first (the longest runs start
    first, so the pool's workers finish together: the map's wall time), then the random
    ones coarsest mesh first, so a check that is stopped part way (SIGTERM, Ctrl-C) has
    finished as many designs as it could."""
    from shellgrip.sweep.screen import DEFAULT_SHELL_MESH, MAX_RESOLVING_MESH, resolving_mesh

    max_shell_mesh = MAX_RESOLVING_MESH if max_shell_mesh is None else max_shell_mesh
    for name, m in (("shell_mesh", shell_mesh), ("max_shell_mesh", max_shell_mesh)):
        if m is not None and (m < 8 or m % 4):
            raise ValueError(f"{name} must be a multiple of 4 and >= 8, got {m}")
    if check_random < 0:
        raise ValueError(f"check_random must be >= 0, got {check_random}")
    from shellgrip.sweep.cases import shell_available
    from shellgrip.sweep.definition import Case, SweepDefinition
    from shellgrip.sweep.executors import run_sweep
    from shellgrip.sweep.screen import CHECK_META, screen_agreement, screen_check_cases
    from shellgrip.sweep.store import SweepStore

    with SweepStore(store, readonly=True) as st:
        screened = st.rows(status="done", solver="axisym")
    unc, drawn = screen_check_cases(defn, screened, check_random, seed)
    if check_random:
        with SweepStore(store) as st:
            st.set_meta(CHECK_META, {"seed": seed, "requested": check_random,
                                     "designs": [[c.hbar, c.tbar] for c in drawn]})
    ok, reason = shell_available()
    info = {"uncertain": len(unc), "random": len(drawn), "shell_available": ok,
            "sent_to_3d": 0}
    chosen = list({c.key: c for c in unc + drawn}.values())  # uncertain first, no twice
    if not chosen:
        info["message"] = "screen: no uncertain designs, nothing to run in 3D"
        return info
    rows = {r["key"]: r for r in screened}
    meshes = [resolving_mesh(rows[c.key], shell_mesh, max_shell_mesh) if resolve_mode
              else shell_mesh for c in chosen]
    # run order: the uncertain designs (they decide the map) before the random check.  The
    # uncertain ones longest first (finest mesh first: the classic longest-processing-time
    # order, so the last run to finish is a short one: the 3D stage of session 11's map at
    # margin 0.05 took 1522 s coarsest first, 1148 s in this order), the random ones
    # coarsest first, so a check stopped part way has the most designs
    uncertain_keys = {c.key for c in unc}
    default = DEFAULT_SHELL_MESH if shell_mesh is None else shell_mesh

    def run_order(i):
        size = default if meshes[i] is None else meshes[i]
        return (0, -size) if chosen[i].key in uncertain_keys else (1, size)

    order = sorted(range(len(chosen)), key=run_order)
    chosen, meshes = [chosen[i] for i in order], [meshes[i] for i in order]
    from shellgrip.analysis.regimes import DEFAULT_CF_AT

    cf_at = cf_at or DEFAULT_CF_AT
    opts = shell_options({}, cf_at, stop_when_decided)
    cases = tuple(Case(c.design, c.settings.replace(solver="shell", mesh=m, options=opts))
                  for c, m in zip(chosen, meshes, strict=True))
    info["meshes"] = {("default" if m is None else str(m)): meshes.count(m)
                      for m in sorted(set(meshes), key=lambda m: -1 if m is None else m)}
    rep = run_sweep(SweepDefinition(cases, "list"), store, workers=workers,
                    scheduler=scheduler, progress=progress, log=log, record_definition=False)
    info["sent_to_3d"] = len(cases)
    info["shell_computed"] = rep.computed
    info["shell_failed"] = rep.failed
    info["shell_unavailable"] = rep.unavailable
    with SweepStore(store, readonly=True) as st:
        info["agreement"] = screen_agreement(st)
    agr = info["agreement"]
    rand_note = ""
    if drawn and "random" in agr["groups"]:
        r, m = agr["groups"]["random"], agr["groups"]["random_map"]
        rand_note = (f"; on the random check the screen agrees on {r['agree']} of "
                     f"{r['compared']}, the map on {m['agree']} of {m['compared']}")
    info["message"] = (
        f"screen: {len(unc)} uncertain design(s)"
        + (f" and {len(drawn)} random one(s)" if drawn else "")
        + f" sent to 3D, {rep.computed} computed, {rep.failed} stopped or failed; "
        f"screen agrees with 3D on {agr['agree']} of {agr['compared']} "
        f"({agr['undetermined']} undetermined in 3D)"
        + rand_note
        if ok else
        f"screen: {len(unc)} uncertain design(s) need 3D, but 3D deflation is not available: "
        f"{reason}; they are recorded as 'unavailable' and a later run computes them")
    return info


@sweep_app.command("status")
@clean_errors
def status_cmd(
    store: Path = typer.Argument(..., help="sweep store (.sqlite)."),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
):
    """Counts per status and regime, and per-case timings, of a store.

    JSON fields: store, counts {status, regime}, timings, owner (the live sweep, if any),
    failed [{hbar, tbar, solver, error}], screen_agreement (the screen against 3D where
    designs have both, see shellgrip.sweep.screen.screen_agreement; null otherwise).
    """
    from shellgrip.sweep.screen import screen_agreement
    from shellgrip.sweep.store import SweepStore

    with SweepStore(store, readonly=True) as st:
        agr = screen_agreement(st)
        out = {"store": str(store), "counts": st.counts(), "timings": st.timings(),
               "owner": st.get_meta("owner"),
               "failed": [{"hbar": r["hbar"], "tbar": r["tbar"], "solver": r["solver"],
                           "error": r["error"]} for r in st.rows(status="failed")],
               "screen_agreement": agr if agr["compared"] or agr["undetermined"] else None}
    if json_out:
        emit_json(out)
        return
    _summary_table(out, to_stderr=False)
    if agr := out["screen_agreement"]:
        echo(f"screen vs 3D: agrees on {agr['agree']} of {agr['compared']} designs "
             f"({agr['undetermined']} undetermined in 3D)" + "".join(
                 f"; {g}: {v['agree']}/{v['compared']}" for g, v in agr["groups"].items()))
    for f in out["failed"][:20]:
        echo(f"failed: hbar={f['hbar']}, tbar={f['tbar']} ({f['solver']}): {f['error']}")


@sweep_app.command("map")
@clean_errors
def map_cmd(
    store: Path = typer.Argument(..., help="sweep store (.sqlite)."),
    out: Path = typer.Option(Path("map.png"), help="PNG to write."),
    log_axes: bool = typer.Option(False, "--log", help="logarithmic hbar and tbar axes."),
    star: list[str] = typer.Option(None, help="design HBAR,TBAR to star (repeatable; default "
                                              "the default design 0.052,0.048)."),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
):
    """Draw the regime map with its boundaries and three example P-V curves.

    JSON fields: map, designs, regime_counts, examples, solvers, uncertain, boundaries,
    shell_results, shell_stopped, shell_under_resolved, screen_agreement, missing_curves
    (example candidates whose curve file could not be read: the map is drawn without
    them).
    """
    from shellgrip.sweep.regime_map import plot_regime_map

    stars = None
    if star:
        try:
            stars = [tuple(float(x) for x in s.split(",")) for s in star]
        except ValueError:
            raise typer.BadParameter(f"expected HBAR,TBAR, got {star!r}",
                                     param_hint="--star") from None
    res = plot_regime_map(store, out, log_axes=log_axes, stars=stars)
    if json_out:
        emit_json(res)
        return
    echo(f"map: {res['map']} ({res['designs']} designs, {', '.join(res['solvers'])})")
    echo("regimes: " + ", ".join(f"{k} {v}" for k, v in res["regime_counts"].items()))


@sweep_app.command("export")
@clean_errors
def export_cmd(
    store: Path = typer.Argument(..., help="sweep store (.sqlite)."),
    csv: Path = typer.Option(None, help="write all rows to this CSV file."),
    parquet: Path = typer.Option(None, help="write all rows to this Parquet file "
                                            "(needs pyarrow)."),
    json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
):
    """Export the store's rows (JSON fields: store, rows, csv, parquet)."""
    from shellgrip.sweep.store import SweepStore

    if not csv and not parquet:
        raise typer.BadParameter("give --csv FILE and/or --parquet FILE")
    out = {"store": str(store)}
    with SweepStore(store, readonly=True) as st:
        if csv:
            out["rows"] = st.export_csv(csv)
            out["csv"] = str(csv)
        if parquet:
            out["rows"] = st.export_parquet(parquet)
            out["parquet"] = str(parquet)
    if json_out:
        emit_json(out)
    else:
        echo(f"{out['rows']} rows -> {', '.join(str(p) for p in (csv, parquet) if p)}",
             quiet=False)
    sys.stdout.flush()
