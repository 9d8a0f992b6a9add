"""
Change a gain: the stability boundary in Kd
===========================================

With Tables 1-2 exactly (no rotor inertia), the sampled derivative loop is stable only while
T·Kd/λ_min(M) stays below about 2, and Table 2's Kd = 1.5 (2.4) diverges. Run the printed
PID-DAC scenario of Fig. 7 for 2 s at a few values of Kd (N m s/rad) with
:meth:`pidac.sim.scenario.Scenario.with_`, and plot the RMS error; a run that diverges is
stopped and reported (``diverged``), not crashed.
"""
import matplotlib.pyplot as plt

import pidac

base = pidac.load_scenario("fig7-pidac-vertical-printed")
kds = [1.0, 1.1, 1.2, 1.3, 1.4, 1.5]
rms, div = [], []
for kd in kds:
    s = pidac.simulate(base.with_(controller={"kd": [kd, kd]}), t_end=2.0).summary()
    rms.append(1e3 * max(s["rms_error"]))
    div.append(s["diverged"])
    print(f"Kd = {kd:.1f}: diverged = {s['diverged']}, worst joint RMS = {rms[-1]:.3g} mrad")

fig, ax = plt.subplots(figsize=(7, 3))
ok = [(k, r) for k, r, d in zip(kds, rms, div) if not d]
ax.plot([k for k, _ in ok], [r for _, r in ok], "o-", label="stable")
top = 1.2 * max(r for _, r in ok)
ax.plot([k for k, d in zip(kds, div) if d], [top] * sum(div), "rx", ms=10, label="diverged")
ax.set_xlabel("Kd [N m s/rad]")
ax.set_ylabel("worst joint RMS error [mrad]")
ax.legend()
ax.grid(alpha=0.3)
