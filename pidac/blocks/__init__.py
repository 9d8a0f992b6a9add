"""The controller's blocks, each a frozen parameter object, a state and a compiled step kernel.

- :mod:`pidac.blocks.encoder`: angle quantization (2π/4000 rad, Table 1);
- :mod:`pidac.blocks.esds`: the ESDS sliding-mode differentiator (Eq. 2-3) and its two-stage cascade;
- :mod:`pidac.blocks.levant`, :mod:`pidac.blocks.backward_difference`, :mod:`pidac.blocks.kalman`:
  other differentiators, for comparison;
- :mod:`pidac.blocks.filters`: the 4 Hz first-order low-pass of the DAC path, the state-variable filter;
- :mod:`pidac.blocks.pid`: PID with integral clamp and anti-windup;
- :mod:`pidac.blocks.dac`: digital acceleration control (Eq. 1) and its readings;
- :mod:`pidac.blocks.rls`: recursive least squares (Eq. 10-11), batch least squares;
- :mod:`pidac.blocks.online_id`: the identification around the RLS (gating, change detection, resets);
- :mod:`pidac.blocks.reference`: the desired trajectory θ_d, θ̇_d, θ̈_d.
"""
