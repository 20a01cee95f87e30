"""Closed-form design check for the default gripper (run: python examples/closed_form_design.py).

Prints the ring-analogy buckling pressure of the default hemisphere, the Zoelly pressure
of the complete sphere of the same thickness, and a coating recipe for its shell.
"""

from __future__ import annotations

from shellgrip import GripperDesign, theory
from shellgrip.coating import plan_coating


def main() -> dict:
    d = GripperDesign()
    E, nu = d.shell.E, d.shell.nu
    pc = float(theory.dome_ring_analogy_pressure(E, nu, d.hbar, d.theta))
    pz = float(theory.zoelly_pressure(E, nu, d.hbar))
    plan = plan_coating(1.45e-3, d.R)
    print(f"ring analogy P_c = {pc:.2f} Pa  (P_c/(E hbar^3) = {pc / (E * d.hbar**3):.4f})")
    print(f"Zoelly (complete sphere) = {pz:.0f} Pa")
    print(f"1.45 mm shell: {plan.n_layers} layers, tau_w = {plan.tau_w:.0f} s")
    return {"P_c_Pa": pc, "P_zoelly_Pa": pz, "n_layers": plan.n_layers, "tau_w_s": plan.tau_w}


if __name__ == "__main__":
    main()
