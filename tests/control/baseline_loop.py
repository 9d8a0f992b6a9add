"""A small closed loop in Python for the baseline laws: plant (pidac.plants.make_plant), a
sense phase (encoder + ESDS twice, or the plant's exact θ, θ̇), a model phase (the paper
arm's M, h, g, Y from the nominal or the true parameters) and a safety phase (hold a
non-finite torque). A test harness, not the lead's controller: it exists so each law's
closed-loop behaviour can be checked before the controller wires them in.
"""
from __future__ import annotations

import numpy as np

import pidac
from pidac.blocks.encoder import PAPER_RESOLUTION, quantize_into
from pidac.blocks.esds import CascadeESDS
from pidac.blocks.pid import PID
from pidac.blocks.reference import pack_reference, reference_into
from pidac.control.laws.ctc import CTC
from pidac.control.laws.gains import GainRule, paper_arm_gains
from pidac.control.laws.indi import INDI
from pidac.control.laws.pd_gravity import PDGravity
from pidac.control.laws.slotine_li import SlotineLi
from pidac.control.laws.tdc import TDC
from pidac.models.paper_arm import bias, forward_dynamics, gravity_torque, inertia
from pidac.models.slotine_li_regressor import slotine_li_regressor

LAWS = ("pid", "pd_gravity", "ctc", "tdc", "indi", "indi_columns", "indi_fixed", "slotine_li")


def make_law(name, gains, J_nom, Y_ref, armature):
    if name == "pid":
        return PID(gains.pid())
    if name == "pd_gravity":
        return PDGravity(gains.pd_gravity())
    if name == "ctc":
        return CTC(gains.ctc())
    if name == "tdc":
        return TDC(gains.tdc())
    if name == "indi":
        return INDI(gains.indi())
    if name == "indi_columns":
        return INDI(gains.indi(estimate="columns"))
    if name == "indi_fixed":
        return INDI(gains.indi(adaptive=False))
    if name == "slotine_li":
        return SlotineLi(gains.slotine_li(J_nom, Y_ref, armature))
    raise ValueError(name)


def run(law: str, scenario: str = "fig7-pidac-vertical", *, t_end: float | None = None,
        sense: str = "esds", model: str = "nominal", seed: int | None = 0, rule: GainRule | None = None,
        payload: bool = True):
    """Run one law; returns a dict of logs (t, q, q_d, tau, sigma) and the model used.

    ``seed`` perturbs the start angle by 1e-7 rad·N(0, 1) (None: the scenario's angle);
    ``model``: the M̂, ĥ, ĝ of the nominal (initial-payload) or the true ("oracle") parameters."""
    sc = pidac.load_scenario(scenario)
    dt = sc.simulation.dt
    t_end = sc.simulation.t_end if t_end is None else t_end
    plant = pidac.plants.make_plant(sc)
    q0 = np.asarray(sc.simulation.initial_angle, float)
    if seed is not None:
        q0 = q0 + 1e-7 * np.random.default_rng(seed).standard_normal(2)
    plant.reset(q0, (0.0, 0.0))
    arm = sc.arm
    Ia = np.asarray(arm.rotor_inertia, float)
    stages = [(1500.0, 160.0, 2.0), (1500.0, 150.0, 20.0)]
    gains, J_nom, Y_ref = paper_arm_gains(arm, dt, stages, rule or GainRule())
    ctl = make_law(law, gains, J_nom, Y_ref, Ia)
    J_model = J_nom.copy()
    rp, rtab = pack_reference(sc.reference.runtime(), 2), np.zeros((0, 3, 2))
    ref = np.zeros((3, 2))
    esds = CascadeESDS()
    qm = np.zeros(2)
    tau_prev = np.zeros(2)
    changes = [(p.t, p.mp) for p in sc.payload] if payload else []
    N = round(t_end / dt)
    log = {k: np.zeros((N, 2)) for k in ("q", "q_d", "tau")}
    log["t"] = np.arange(N) * dt
    log["sigma"] = np.zeros((N, 9)) if law == "slotine_li" else None
    started = False
    for k in range(N):
        t = k * dt
        while changes and t >= changes[0][0] - 1e-12:
            plant.set_payload(changes.pop(0)[1])
            if model == "oracle":
                J_model = plant.arm.base_params()
        reference_into(rp, rtab, t, ref)
        # sense
        if sense == "esds":
            quantize_into(plant.x[:2].copy(), PAPER_RESOLUTION, False, qm)
            if not started:
                esds.reset(qm)
                started = True
            dq, ddq = esds.step(qm)
        else:
            qm = plant.q
            dq = plant.dq
            ddq = forward_dynamics(plant.J, qm, dq, tau_prev, plant.armature, "tanh", 1e-3)
        # model + law
        if law == "pid":
            tau = ctl.step(ref[0] - qm, ref[1] - dq)
        elif law == "pd_gravity":
            tau = ctl.step(ref, qm, dq, gravity_torque(J_model, qm))
        elif law == "ctc":
            tau = ctl.step(ref, qm, dq, inertia(J_model, qm) + np.diag(Ia), bias(J_model, qm, dq))
        elif law in ("tdc", "indi", "indi_columns", "indi_fixed"):
            tau = ctl.step(ref, qm, dq, ddq, tau_prev)
        else:
            dq_r, ddq_r = ctl.reference(ref, qm, dq)
            tau = ctl.step(slotine_li_regressor(qm, dq, dq_r, ddq_r))
            log["sigma"][k] = ctl.sigma
        # safety
        if not np.all(np.isfinite(tau)):
            tau = tau_prev.copy()
        log["q_d"][k] = ref[0]
        log["q"][k] = plant.q
        tau_prev = plant.step(tau)
        log["tau"][k] = tau_prev
    log["J_true_end"] = plant.arm.base_params()
    log["J_nom"] = J_nom
    log["gains"] = gains
    return log


def window_rms(log, t0, t1):
    """RMS of θ_d - θ (true angles) over [t0, t1) per joint [rad]."""
    m = (log["t"] >= t0) & (log["t"] < t1)
    e = log["q_d"][m] - log["q"][m]
    return np.sqrt(np.mean(e ** 2, axis=0))


def summary(log, t_change=7.5):
    t_end = log["t"][-1] + (log["t"][1] - log["t"][0])
    e = log["q_d"] - log["q"]
    out = {"rms": np.sqrt(np.mean(e ** 2, axis=0)), "max": np.max(np.abs(e), axis=0),
           "rms_after": window_rms(log, t_change, t_end),
           "first2": window_rms(log, t_change, t_change + 2.0),
           "last2": window_rms(log, t_end - 2.0, t_end),
           "finite": bool(np.all(np.isfinite(log["q"]))),
           "tau_rms": np.sqrt(np.mean(log["tau"] ** 2, axis=0))}
    return out


def hf_rms(x, dt, f_cut=20.0):
    """RMS of the content of x (N, n) above f_cut [Hz] (FFT of the mean-removed signal)."""
    X = np.fft.rfft(x - x.mean(axis=0), axis=0)
    f = np.fft.rfftfreq(x.shape[0], dt)
    X[f <= f_cut] = 0.0
    return np.sqrt(np.mean(np.fft.irfft(X, n=x.shape[0], axis=0) ** 2, axis=0))


if __name__ == "__main__":   # measurements for the report
    import sys
    for law in (sys.argv[1:] or LAWS):
        for model in ("oracle", "nominal"):
            lg = run(law, model=model)
            s = summary(lg)
            print(f"{law:11s} {model:8s} rms {1e3 * s['rms']} after {1e3 * s['rms_after']} "
                  f"first2 {1e3 * s['first2']} last2 {1e3 * s['last2']} max {1e3 * s['max']} "
                  f"tau_hf {hf_rms(lg['tau'], 2e-3)} finite {s['finite']}")
            if law in ("pid", "tdc", "indi", "indi_columns", "indi_fixed"):
                break
