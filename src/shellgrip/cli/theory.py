"""``shellgrip theory``: closed-form buckling tables (SPEC section 2)."""

from __future__ import annotations

import math

import numpy as np
import typer

from shellgrip.cli.common import clean_errors, echo, emit_json


def parse_values(text: str, option: str) -> np.ndarray:
    """'0.052' -> [0.052]; '0.005:0.1:20' -> 20 values evenly spaced (inclusive)."""
    try:
        parts = [float(p) for p in text.split(":")]
    except ValueError:
        raise typer.BadParameter(f"expected a number or start:stop:count, got {text!r}",
                                 param_hint=option) from None
    if len(parts) == 1:
        return np.array(parts)
    if len(parts) == 3 and parts[2] >= 1 and parts[2] == int(parts[2]):
        return np.linspace(parts[0], parts[1], int(parts[2]))
    raise typer.BadParameter(f"expected a number or start:stop:count, got {text!r}",
                             param_hint=option)


def theory_table(hbars, thetas_deg, E: float, nu: float) -> list[dict]:
    from shellgrip import theory

    rows = []
    for hb in hbars:
        for th in thetas_deg:
            if not (0 < th <= 180) or not (hb > 0):
                raise ValueError(f"need hbar > 0 and 0 < theta <= 180 deg, got hbar={hb}, "
                                 f"theta={th}")
            thr = math.radians(th)
            pc = float(theory.dome_ring_analogy_pressure(E, nu, hb, thr)) if th < 180 else math.inf
            rows.append({
                "hbar": float(hb),
                "theta_deg": float(th),
                "P_c_Pa": pc,
                "P_norm": float(theory.normalized_pressure(pc, E, hb)),
                "theta_over_sqrt_hbar": float(theory.normalized_angle(thr, hb)),
                "P_zoelly_Pa": float(theory.zoelly_pressure(E, nu, hb)),
                "P_zoelly_norm": float(theory.normalized_pressure(
                    theory.zoelly_pressure(E, nu, hb), E, hb)),
            })
    return rows


def plot_theory(rows, path, E, nu) -> None:
    from shellgrip import theory
    from shellgrip.plots import new_figure, save

    fig, (a1, a2) = new_figure(1, 2, figsize=(11, 4.2))
    hb = np.geomspace(0.005, 0.1, 60)
    for th in (30, 60, 90, 120, 150):
        pc = theory.dome_ring_analogy_pressure(E, nu, hb, math.radians(th))
        a1.plot(hb, theory.normalized_pressure(pc, E, hb), label=f"theta = {th} deg")
    a1.set_xscale("log")
    a1.set_yscale("log")
    a1.set_xlabel(r"$\bar h = h/R$")
    a1.set_ylabel(r"$P_c / (E \bar h^3)$")
    a1.set_title("Ring analogy (approximation)")
    a1.legend(fontsize=8)
    for hbv in (0.01, 0.05, 0.1):
        th = np.radians(np.linspace(5, 179, 200))
        pc = theory.dome_ring_analogy_pressure(E, nu, hbv, th)
        a2.plot(theory.normalized_angle(th, hbv), theory.normalized_pressure(pc, E, hbv),
                label=f"hbar = {hbv}")
        a2.plot(theory.normalized_angle(math.pi, hbv),
                theory.normalized_pressure(theory.zoelly_pressure(E, nu, hbv), E, hbv), "k*")
    a2.set_yscale("log")
    a2.set_xlabel(r"$\theta / \sqrt{\bar h}$")
    a2.set_ylabel(r"$P_c / (E \bar h^3)$")
    a2.set_title("stars: Zoelly (complete sphere)")
    a2.legend(fontsize=8)
    for r in rows:
        if math.isfinite(r["P_norm"]):
            a1.plot(r["hbar"], r["P_norm"], "ko", ms=4)
    save(fig, path)


def register(app: typer.Typer) -> None:
    @app.command("theory")
    @clean_errors
    def theory_cmd(
        hbar: str = typer.Option("0.052", help="h/R: a value or start:stop:count."),
        theta: str = typer.Option("90", help="cap angle in degrees: a value or start:stop:count."),
        E: float = typer.Option(None, "--E", help="Young's modulus in Pa (default: shell preset)."),
        nu: float = typer.Option(None, help="Poisson's ratio (default: shell preset, 0.4998)."),
        plot: str = typer.Option(None, help="write the normalised curves to this PNG."),
        json_out: bool = typer.Option(False, "--json", help="print one JSON object."),
    ):
        """Ring-analogy dome buckling pressure P_c = E/(4(1-nu^2)) hbar^3 csc^3(theta).

        JSON fields: E_Pa, nu, rows (hbar, theta_deg, P_c_Pa, P_norm = P_c/(E hbar^3),
        theta_over_sqrt_hbar, P_zoelly_Pa, P_zoelly_norm), and for a single design also
        P_c_Pa and P_norm at the top level.
        """
        from shellgrip.materials import ELITE_DOUBLE_32

        E_ = E if E is not None else ELITE_DOUBLE_32.E
        nu_ = nu if nu is not None else ELITE_DOUBLE_32.nu
        rows = theory_table(parse_values(hbar, "--hbar"), parse_values(theta, "--theta"), E_, nu_)
        out = {"E_Pa": E_, "nu": nu_, "model": "ring analogy (approximation)", "rows": rows}
        if len(rows) == 1:
            out["P_c_Pa"] = rows[0]["P_c_Pa"]
            out["P_norm"] = rows[0]["P_norm"]
        if plot:
            plot_theory(rows, plot, E_, nu_)
            out["plot"] = plot
        if json_out:
            emit_json(out)
            return
        echo(f"ring analogy, E = {E_:.6g} Pa, nu = {nu_}")
        echo(f"{'hbar':>8} {'theta':>7} {'P_c (Pa)':>12} {'P/(E h^3)':>10} "
             f"{'th/sqrt(h)':>10} {'Zoelly (Pa)':>12}")
        for r in rows:
            echo(f"{r['hbar']:8.4f} {r['theta_deg']:7.2f} {r['P_c_Pa']:12.5g} "
                 f"{r['P_norm']:10.4f} {r['theta_over_sqrt_hbar']:10.3f} {r['P_zoelly_Pa']:12.5g}")
        if plot:
            echo(f"plot: {plot}")
