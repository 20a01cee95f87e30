"""Material presets of the reference gripper (SPEC section 1)."""

from shellgrip.materials.models import CompressibleNeoHookean, Gent

#: Zhermack Elite Double 32, the shell: nearly incompressible neo-Hookean,
#: G = 0.375 MPa, nu = 0.4998 (E = 1.12485 MPa), rho = 1070 kg/m^3 (SPEC section 1).
ELITE_DOUBLE_32 = CompressibleNeoHookean(
    G=0.375e6, poisson=0.4998, density=1070.0, name="Elite Double 32"
)

#: Smooth-On Ecoflex 00-30, the film: incompressible Gent, G = 19.43 kPa, Jm = 37.54,
#: rho = 1070 kg/m^3 (SPEC section 1).
ECOFLEX_00_30 = Gent(G=19.43e3, Jm=37.54, density=1070.0, name="Ecoflex 00-30")
