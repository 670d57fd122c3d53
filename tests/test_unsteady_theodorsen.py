"""Small-amplitude harmonic heave of a high aspect-ratio wing against Theodorsen (METHOD.md §10.6).

2-D theory for h = h0 sin(omega t) (positive up), b = c/2 [Theodorsen 1935; KP §13.8]:
L' = pi rho b² (-hddot) + 2 pi rho U b C(k) (-hdot), C(k) = H1(k) / (H1(k) + i H0(k)).
The BEM's mid-span sectional lift (s/c = 20, h0/c = 0.05, k = 0.5, prescribed wake) is compared
in amplitude and phase over the 4th period. Tolerance 5% / 4 deg: the thick section raises the
circulatory lift (2-D panel factor 1.10 in steady flow) while the finite span lowers it at
mid-span (~3% at s/c = 20 by lifting-line theory), and the chordwise discretisation moves it by
a few % more (measured: 1.045 at N_c = 16, 0.996 at N_c = 32; phase -1.3 / -2.1 deg).
"""

import numpy as np
from scipy.special import hankel2

from tbem.config import Case, HeaveConfig, NumericsConfig, PitchConfig, WingConfig
from tbem.unsteady import Simulation


def test_heave_lift_matches_theodorsen():
    k, c, U, h0, rho = 0.5, 1.0, 1.0, 0.05, 1000.0
    nc, ns, spp = 32, 16, 40
    f = k * U / (np.pi * c)
    case = Case(wing=WingConfig(span=20.0, chord=c), heave=HeaveConfig(amplitude=h0, strouhal=None, frequency=f),
                pitch=PitchConfig(amplitude_deg=0.0),
                numerics=NumericsConfig(chordwise=nc, spanwise=ns, steps_per_period=spp, periods=4, wake="prescribed"))
    sim = Simulation(case)
    mid = [ns // 2 - 1, ns // 2]
    z = sim.te_body[:, 2]
    width = z[mid[-1] + 1] - z[mid[0]]
    lift = []
    while sim.proceed:
        r = sim.step()
        pa = -(0.5 * rho * U**2) * r.cp[:, None] * (sim.panels_body.vector_area @ r.state.rotation.T)
        lift.append(pa.reshape(2 * nc, ns, 3)[:, mid, 1].sum() / width)
    t = sim.history["t"][3 * spp:]
    w = 2 * np.pi * f
    a, b = np.linalg.lstsq(np.column_stack([np.cos(w * t), np.sin(w * t)]), np.array(lift[3 * spp:]), rcond=None)[0]
    bem = a - 1j * b  # L(t) = Re(bem e^{i w t})
    C = hankel2(1, k) / (hankel2(1, k) + 1j * hankel2(0, k))
    h_hat = -1j * h0  # h = Re(h_hat e^{i w t})
    theory = np.pi * rho * (c / 2) ** 2 * w**2 * h_hat - 2 * np.pi * rho * U * (c / 2) * C * 1j * w * h_hat
    ratio = abs(bem) / abs(theory)
    phase = np.degrees(np.angle(bem / theory))
    assert 0.95 < ratio < 1.05, ratio
    assert abs(phase) < 4.0, phase
