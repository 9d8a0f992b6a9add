"""
Simulate a built-in scenario
============================

Run the paper's PID-DAC scenario (Fig. 7, the working variant) for 3 s and plot the tracking
error of each joint, in mrad.
"""
import matplotlib.pyplot as plt

import pidac

sc = pidac.load_scenario("fig7-pidac-vertical")
res = pidac.simulate(sc, t_end=3.0)
s = res.summary()
print("diverged:", s["diverged"], " RMS error per joint [mrad]:", [round(1e3 * v, 3) for v in s["rms_error"]])

fig, ax = plt.subplots(figsize=(7, 3))
for j in range(res.n):
    ax.plot(res.t, 1e3 * res.error[:, j], lw=0.8, label=f"joint {j + 1}")
ax.set_xlabel("time [s]")
ax.set_ylabel("error [mrad]")
ax.legend()
ax.grid(alpha=0.3)
