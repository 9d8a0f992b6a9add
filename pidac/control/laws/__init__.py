"""Control laws over n joints, each a pure compiled kernel with frozen parameters.

A controller sample is composed in phases (the lead's controller): a shared *sense* phase
(encoder, input checks, differentiator: θ_m, θ̇_e, θ̈_e), a *model* phase (M̂, ĥ, ĝ, Y as
arrays), the *law* (here), and a shared *safety* phase (a non-finite torque is held,
saturation with anti-windup). A law reads arrays and writes the torque into ``out``; it never
allocates. ``ref`` is (3, n) = [θ_d, θ̇_d, θ̈_d].

| law | module | needs per sample | state |
|---|---|---|---|
| computed torque | :mod:`.ctc` | θ_m, θ̇_e; M̂ (n, n), ĥ (n,) | ∫e (n,) |
| PD + gravity | :mod:`.pd_gravity` | θ_m, θ̇_e; ĝ (n,) | none |
| time-delay control | :mod:`.tdc` | θ_m, θ̇_e, θ̈_e; τ_applied(k-1) | θ̈_e(k-1) (n,) |
| INDI | :mod:`.indi` | θ_m, θ̇_e, θ̈_e; τ_applied(k-1) | filters, Ĝ (n, n) |
| Slotine-Li | :mod:`.slotine_li` | θ_m, θ̇_e; Y(θ_m, θ̇_e, θ̇_r, θ̈_r) (n, p) | σ̂ (p,) |

Gains come from one rule for all laws: :mod:`.gains`.
"""
