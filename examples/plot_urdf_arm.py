"""
An arm from a URDF, in a loop you write
=======================================

Build a robot model from a URDF with Pinocchio (:func:`pidac.models.from_urdf`), the plant that
simulates it (:func:`pidac.plants.urdf.make_urdf_plant`), and PID-DAC on that model
(:class:`pidac.control.controller.Controller`), then run the sampled loop by hand: one
``ctl.step(q, t)`` and one ``plant.step(tau)`` per 2 ms sample. The URDF here is the paper's
2-link arm as shipped with pidac; any serial arm's URDF works the same way.
"""
from importlib.resources import files

import matplotlib.pyplot as plt
import numpy as np

from pidac.control.config import ControllerConfig
from pidac.control.controller import Controller
from pidac.models import from_urdf
from pidac.plants.urdf import make_urdf_plant
from pidac.sim.trajectory import table_from_callable

model = from_urdf(str(files("pidac") / "models/data/paper_arm.urdf"))
dt, n_samples = 2e-3, 1500          # 3 s
w = 2 * np.pi * 0.25                # a 4 s sine on both joints, 0.3 rad


def reference(t):
    """[θ_d, θ̇_d, θ̈_d] (rad, rad/s, rad/s²) at time t."""
    s, c = np.sin(w * t), np.cos(w * t)
    return np.array([[0.3 * s] * 2, [0.3 * w * c] * 2, [-0.3 * w * w * s] * 2])


table = table_from_callable(reference, model.n, dt, n_samples + 1)
# Table 2's Kd = 1.5 would make this loop unstable: the URDF arm has no rotor inertia and
# λ_min(M) = 6.6e-4 kg m² at q = 0, so a sampled derivative loop needs T·Kd/λ_min < 2, that is
# Kd < 0.66 N m s/rad (see "The paper and pidac"). These gains are stable, not tuned.
ctl = Controller(ControllerConfig(kind="pidac", kp=(3.0, 1.0), kd=(0.5, 0.3)), model, dt=dt, reference=table)
plant = make_urdf_plant(model)

t = np.arange(n_samples) * dt
err = np.empty((n_samples, model.n))
for k in range(n_samples):
    tau = ctl.step(plant.q, t[k])          # encoder angles in, torque [N m] out
    err[k] = table[k, 0] - plant.q
    plant.step(tau)

print(f"n = {model.n} joints, p = {model.base.rank} base parameters; "
      f"RMS error over the last 2 s: {1e3 * np.sqrt(np.mean(err[500:] ** 2, axis=0)).round(3)} mrad")
fig, ax = plt.subplots(figsize=(7, 3))
ax.plot(t, 1e3 * err, lw=0.8)
ax.set_xlabel("time [s]")
ax.set_ylabel("error [mrad]")
ax.legend([f"joint {j + 1}" for j in range(model.n)])
ax.grid(alpha=0.3)
