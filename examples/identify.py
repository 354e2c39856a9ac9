"""The paper's commissioning, then the model as a control engineer uses it.

P control (Kp = 2.5 kPa/mm) on a square wave, batch least squares on eq. (11) (Sec. III-B), the fit % on
held-out data, and the model as a python-control TransferFunction (with the ``control`` extra: pip install
'pneutune[control]'): its poles, its DC behaviour, its step response.

    python examples/identify.py
"""

import numpy as np

from pneutune.control import ValveMap
from pneutune.factory import identify_plant
from pneutune.ident import fit_integrating_model, holdout_fit
from pneutune.rig import AIRPEL as plant

model, trace = identify_plant(plant, ValveMap.for_rig(plant), excitation=(5.0, 0.25, 16.0), seed=0)
print(f"a1 = {model.a1:.4f}, b2 = {model.b2:.5f} mm/kPa/sample^2, balance {model.balance_kpa:.1f} kPa")
print(f"(the paper: a1 = -0.75, b2 = 0.0591; the twin's true balance {plant.nominal_balance_kpa:.1f} kPa)")

y, u = trace["position_mm"], trace["u_prime_kpa"]
held = holdout_fit(y, u, sample_time=plant.sample_time)
print(
    f"fit on held-out data: {held.fit_pct:.1f} % of the velocity of the last {held.n_holdout} samples, predicted by "
    f"the model fitted to the first {held.n_fit} ({held.fit_pct_train:.1f} % on those)"
)
assert fit_integrating_model(y, u, sample_time=plant.sample_time) == model  # the same fit as the commissioning's

try:
    import control
except ImportError:
    print("python-control is not installed: pip install 'pneutune[control]' for the TransferFunction")
else:
    G = model.to_control()  # u' (kPa) -> y (mm), balance removed, dt = Ts
    print(G)
    print(
        "poles:", ", ".join(f"{p.real:.4f}" for p in np.sort(G.poles().real)), "(1: the integrator; -a1: the velocity)"
    )
    t, yy = control.step_response(G, T=np.arange(0, 20) * plant.sample_time)
    print(f"a 1 kPa step of u' moves the load {yy[-1]:.2f} mm in {t[-1]:.2f} s (an integrator: it keeps moving)")
