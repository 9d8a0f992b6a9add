"""Scenarios: validated configuration of one closed-loop run, read from TOML files.

Every table and key is checked by pydantic: unknown keys, wrong types, non-finite numbers and
non-physical values are rejected with a one-line message naming the key
(:class:`ScenarioError`). Validation is strict: a string is not a number (``t_end = "15"`` is
an error, not 15 s), a number is not a boolean, a boolean is not a number; an integer is
accepted where a float is expected. Cross-field checks: cut-off frequencies below Nyquist, a
reference period of at least two samples, a start inside the divergence bound, finite base
parameters J1..J9, a log that fits in memory. Built-in scenarios live in ``pidac/paper/scenarios/*.toml``; ``pidac
scenarios --show NAME`` prints one to copy and edit.
"""
from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator

from ..models.paper_arm import ArmParams

__all__ = ["Scenario", "ScenarioError", "load_scenario", "builtin_names", "builtin_text",
           "parse_scenario"]


MAX_LOG_ROWS = 10_000_000   # ~1.4 GB of log arrays with σ̂


# plausibility bounds on the arm beyond ArmParams' own (>= 0, > 0, centre of mass on the link)
_ARM_RANGES = [(("m1", "m2", "mj2", "mp"), 1e3, "kg"), (("l1", "l2"), 10.0, "m"),
               (("ig1", "ig2"), 1e3, "kg m²"), (("cv1", "cv2"), 1e3, "N m s/rad"),
               (("cc1", "cc2"), 1e3, "N m"), (("g",), 100.0, "m/s²")]


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message is one line and names the problem."""


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=False)


Pair = tuple[float, float]


class Simulation(_M):
    t_end: float = Field(15.0, gt=0, le=1e6, description="duration [s] (paper: 15)")
    dt: float = Field(2e-3, gt=0, le=0.1, description="sample period T [s] (paper: 2 ms)")
    substeps: int = Field(20, ge=1, le=10000, description="RK4 sub-steps per sample (20: 0.1 ms)")
    plant: Literal["native", "mujoco"] = "native"
    friction: Literal["tanh", "sign", "none", "frictionloss"] = Field(
        "tanh", description="Coulomb friction treatment in the plant ('frictionloss': MuJoCo only)")
    friction_eps: float = Field(1e-3, gt=0, le=1.0, description="ε of tanh(θ̇/ε) [rad/s]")
    mujoco_integrator: Literal["RK4", "Euler", "implicitfast"] = "RK4"
    bound: float = Field(2 * math.pi, gt=0, description="|θ| past this [rad] counts as divergence")
    initial_angle: Pair = (0.0, 0.0)
    initial_perturbation: float = Field(0.0, ge=0, le=0.1, description="seeded uniform start offset [rad]")
    seed: int = Field(0, ge=0)
    log_stride: int = Field(1, ge=1)


class Payload(_M):
    t: float = Field(ge=0, description="time of the change [s]")
    mp: float = Field(ge=0, le=100, description="new payload mass [kg]")


class Reference(_M):
    amplitude: float = Field(0.7, ge=0, le=3.0, description="A in θ_d = A sin(2πt/P) [rad]")
    period: float = Field(5.0, gt=0, description="P [s]")
    identification_phase: float = Field(0.0, ge=0, description="s of multi-sine before the task")
    multisine_amplitude: float = Field(0.5, ge=0, le=1.5, description="peak of the multi-sine [rad]")

    @model_validator(mode="after")
    def _phase(self):
        if 0 < self.identification_phase < 1.0:
            raise ValueError("identification_phase must be 0 or at least 1 s (fade in and out)")
        return self


class Identification(_M):
    enabled: bool = False
    signals: Literal["esds", "svf"] = "esds"
    svf_cutoff_hz: float = Field(8.0, gt=0, le=100)
    filter_columns: bool = Field(False, description="svf: filter the gravity and Coulomb columns of Λ as columns")
    warmup: float = Field(0.0, ge=0)
    sigma0: Literal["zero", "nominal"] = "zero"
    p0: float = Field(100.0, gt=0, le=1e10)
    forgetting: float = Field(1.0, gt=0, le=1)
    trace_max: float | None = Field(None, gt=0)
    detect: bool = False
    detect_threshold: float = Field(0.05, ge=0)
    detect_count: int = Field(10, ge=1)
    blanking: float = Field(0.2, ge=0, le=10, description="s without updates after a detected jump")
    refractory: float = Field(1.0, ge=0, le=100, description="s after the blanking without a new detection")
    p_reset: float = Field(1.0, gt=0, le=1e10)
    reset_scope: Literal["all", "payload", "tip-mass"] = Field(
        "all", description="covariance reset: every parameter, only J1-J3, J8, J9, or along ∂σ/∂m_p")
    projection: bool = False
    projection_mode: Literal["clamp", "consistent"] = Field(
        "clamp", description="clamp J1-J3 only, or clamp and shift the others by their regression under P")
    jmin: float = Field(1e-5, gt=0)
    margin: float = Field(0.05, ge=0, lt=1)
    feedforward_at: Literal["reference", "measured"] = Field(
        "reference", description="controller.feedforward: gravity at θ_d or at the measured θ")
    excitation: float = Field(0.0, ge=0)


class Controller(_M):
    kind: Literal["pid", "pidac"] = "pidac"
    mass_matrix: Literal["nominal", "estimate", "oracle", "zero", "scaled-true"] = "nominal"
    mass_scale: float = Field(1.0, ge=0, le=10)
    mhat_fallback: Literal["none", "projection", "nominal"] = "projection"
    memory: Literal["applied", "prefilter", "dac"] = "applied"
    lpf_position: Literal["dac-path", "whole", "none"] = "dac-path"
    lpf_cutoff_hz: float = Field(4.0, gt=0, le=249)
    kp: Pair = (1.5, 1.5)
    ki: Pair = (0.05, 0.05)
    kd: Pair = (1.5, 1.5)
    integral: Literal["time", "sum"] = "time"
    integral_limit: float | None = Field(None, gt=0)
    esds: Literal["stage", "joint"] = Field(
        "stage", description="Table 2 subscripts: 1/2 = ESDS stage (default) or joint")
    esds_ur2: Pair = Field((1500.0, 1500.0), description="ESDS UR² [rad/s² resp. rad/s³], "
                           "subscripts 1, 2 (Table 2)")
    esds_s: Pair = Field((160.0, 150.0), description="ESDS S [1/s], subscripts 1, 2 (Table 2)")
    esds_phi: Pair = Field((2.0, 20.0), description="ESDS boundary layer φ, subscripts 1, 2 (Table 2)")
    esds_method: Literal["euler", "semi-implicit"] = "euler"
    esds_substeps: int = Field(1, ge=1, le=1000)
    model_payload: float | None = Field(None, ge=0, le=100, description="payload the model assumes [kg]; None: the initial one")
    model_rotor_inertia: Literal["plant", "none"] | Pair = Field(
        "plant", description="rotor inertia the controller knows: the plant's, none, or values")
    feedforward: Literal["none", "gravity", "gravity+friction"] = "none"
    torque_limit: Pair | None = None
    glitch_threshold: float = Field(0.2, gt=0, le=10, description="rad per sample: a larger jump is a glitch")
    angle_limit: float = Field(2 * math.pi, gt=0, le=100, description="|θ_m| beyond it [rad] is a sensor fault")
    encoder_resolution: float = Field(2 * math.pi / 4000, ge=0, le=0.1,
                                      description="encoder step [rad] (Table 1: 2π/4000; 0 = ideal)")
    encoder_rounding: Literal["round", "floor"] = "round"
    identification: Identification = Identification()

    @field_validator("esds_ur2", "esds_s", "esds_phi")
    @classmethod
    def _esds_positive(cls, v):
        if any(not 0 < x <= 1e9 for x in v):
            raise ValueError(f"ESDS parameters must be in (0, 1e9], got {list(v)}")
        return v

    @field_validator("kp", "ki", "kd")
    @classmethod
    def _gain(cls, v):
        if any(g < 0 or g > 1e4 for g in v):
            raise ValueError(f"gains must be in [0, 1e4], got {list(v)}")
        return v

    @field_validator("torque_limit")
    @classmethod
    def _tl(cls, v):
        if v is not None and any(x <= 0 for x in v):
            raise ValueError(f"torque_limit must be > 0, got {list(v)}")
        return v

    @field_validator("model_rotor_inertia")
    @classmethod
    def _mri(cls, v):
        if isinstance(v, tuple) and any(x < 0 or x > 1.0 for x in v):
            raise ValueError(f"model_rotor_inertia must be in [0, 1] kg m², got {list(v)}")
        return v

    @model_validator(mode="after")
    def _consistent(self):
        if (self.mass_matrix == "estimate" or self.feedforward != "none") and not self.identification.enabled:
            raise ValueError(f"mass_matrix = '{self.mass_matrix}' / feedforward = '{self.feedforward}' "
                             "need [controller.identification] enabled = true")
        return self


class Faults(_M):
    noise_std: float = Field(0.0, ge=0, le=1, description="sensor noise before the encoder [rad]")
    spike_prob: float = Field(0.0, ge=0, le=1, description="probability of an encoder spike per sample")
    spike_mag: float = Field(0.0, ge=0, le=100, description="spike height [rad]")
    freeze_start: float = Field(0.0, ge=0, description="frozen encoder from [s]")
    freeze_end: float = Field(0.0, ge=0, description="frozen encoder until [s]")
    drop_prob: float = Field(0.0, ge=0, le=1, description="probability of a dropped controller sample")
    jitter: float = Field(0.0, ge=0, lt=0.5, description="sample-time jitter, fraction of T (uniform ±)")
    delay: int = Field(0, ge=0, le=1, description="actuator delay [samples]")

    @model_validator(mode="after")
    def _freeze(self):
        if self.freeze_end < self.freeze_start:
            raise ValueError("freeze_end must not be before freeze_start")
        return self

    def any_random(self) -> bool:
        return any(v > 0 for v in (self.noise_std, self.spike_prob, self.drop_prob, self.jitter))


class Scenario(_M):
    """One run, validated. ``source`` says where it was read from (a built-in name, a file, or
    "python"); copies made by :meth:`with_` say "<source> (modified)"."""
    _source: str = PrivateAttr("python")
    name: str = Field("custom", min_length=1, max_length=100)
    description: str = ""
    figure: str = Field("", description="paper figure this reproduces, if any")
    variant: Literal["working", "printed", "study", "custom"] = "custom"
    simulation: Simulation = Simulation()
    arm: ArmParams = ArmParams.paper()
    payload: list[Payload] = []
    reference: Reference = Reference()
    controller: Controller = Controller()
    faults: Faults = Faults()

    @model_validator(mode="after")
    def _checks(self):
        if self.simulation.friction == "frictionloss" and self.simulation.plant != "mujoco":
            raise ValueError("simulation.friction = 'frictionloss' needs simulation.plant = 'mujoco'")
        times = [p.t for p in self.payload]
        if times != sorted(times):
            raise ValueError("payload: changes must be in time order")
        s, c = self.simulation, self.controller
        nyq = 0.5 / s.dt
        if not c.lpf_cutoff_hz < nyq:
            raise ValueError(f"controller.lpf_cutoff_hz = {c.lpf_cutoff_hz:g} Hz must be below the "
                             f"Nyquist frequency {nyq:g} Hz of simulation.dt = {s.dt:g} s")
        if c.identification.signals == "svf" and not c.identification.svf_cutoff_hz < nyq:
            raise ValueError(f"controller.identification.svf_cutoff_hz = {c.identification.svf_cutoff_hz:g} Hz "
                             f"must be below the Nyquist frequency {nyq:g} Hz")
        if self.reference.period < 2 * s.dt:
            raise ValueError(f"reference.period = {self.reference.period:g} s must be at least two "
                             f"samples (2 * simulation.dt = {2 * s.dt:g} s)")
        if max(abs(a) for a in s.initial_angle) >= s.bound:
            raise ValueError(f"simulation.initial_angle {list(s.initial_angle)} lies outside "
                             f"simulation.bound = {s.bound:g} rad")
        a = self.arm
        for keys, hi, unit in _ARM_RANGES:
            for k in keys:
                if getattr(a, k) > hi:
                    raise ValueError(f"arm.{k} = {getattr(a, k):g} {unit} is out of range (at most {hi:g} {unit})")
        for label, arm in [("arm", self.arm)] + [(f"payload.{i}", self.arm.replace(mp=p.mp))
                                                 for i, p in enumerate(self.payload)]:
            if not all(math.isfinite(v) for v in arm.base_params()):
                raise ValueError(f"{label}: the arm parameters give non-finite J1..J9 (values too large)")
        rows = round(s.t_end / s.dt) / s.log_stride
        if rows > MAX_LOG_ROWS:
            raise ValueError(f"simulation: t_end / dt / log_stride = {rows:.3g} logged samples is more than "
                             f"{MAX_LOG_ROWS:.0e}; raise simulation.log_stride")
        if s.plant == "mujoco" and self.faults.jitter > 0:
            raise ValueError("faults.jitter is only supported on simulation.plant = 'native'")
        return self

    @property
    def t_change(self) -> float | None:
        """Time of the first payload change, if any."""
        return self.payload[0].t if self.payload else None

    def with_(self, **sections) -> "Scenario":
        """A validated copy with top-level sections or their keys replaced (dicts merge)."""
        data = self.model_dump()
        for k, v in sections.items():
            if isinstance(v, dict) and isinstance(data.get(k), dict):
                data[k] = _merge(data[k], v)
            else:
                data[k] = v
        out = parse_scenario(data, source=self.name)
        out._source = self._source if self._source.endswith("(modified)") else f"{self._source} (modified)"
        return out

    @property
    def source(self) -> str:
        return self._source


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(a[k], v) if isinstance(v, dict) and isinstance(a.get(k), dict) else v
    return out


def _loc(e) -> str:
    # drop pydantic's union-member tags ("literal['plant','none']", "tuple[float, float]")
    parts = [str(p) for p in e["loc"] if not (isinstance(p, str) and ("[" in p or p.startswith("function-")))]
    return ".".join(parts) or "(top level)"


def _msg(e) -> str:
    msg = e["msg"].replace("\n", " ")
    if e["type"] == "extra_forbidden":
        return "unknown key"
    if msg.startswith("Value error, "):
        return msg[len("Value error, "):]
    v = e.get("input")
    if isinstance(v, (bool, int, float, str)) and e["type"] != "missing":
        r = repr(v)
        msg += f", got {r if len(r) <= 40 else r[:37] + '...'}"
    return msg


def one_line(err: ValidationError, source: str) -> str:
    """A pydantic error as one line: ``source: dotted.key: what is wrong``."""
    errs = err.errors()
    loc = _loc(errs[0])
    same = [e for e in errs if _loc(e) == loc]            # the alternatives of a union field
    msg = " / ".join(dict.fromkeys(_msg(e) for e in same))
    more = len({_loc(e) for e in errs}) - 1
    tail = f" (and {more} more problem{'s' if more > 1 else ''})" if more else ""
    if loc == "(top level)" and errs[0]["type"] == "value_error":
        return f"{source}: {msg}{tail}".replace("\n", " ")      # the message names the keys
    return f"{source}: {loc}: {msg}{tail}".replace("\n", " ")


_one_line = one_line


def _prepare(data, top: bool = True):
    """Plain Python values for strict validation: arrays/lists → tuples (``payload`` stays a
    list of tables), numpy scalars → Python scalars."""
    if isinstance(data, dict):
        return {k: (list(_prepare(v, False)) if top and k == "payload" and isinstance(v, (list, tuple))
                    else _prepare(v, False)) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return tuple(_prepare(v, False) for v in data)
    if isinstance(data, np.ndarray):
        return tuple(_prepare(v, False) for v in data.tolist())
    if isinstance(data, np.generic):
        return data.item()
    return data


def parse_scenario(data: dict, source: str = "scenario") -> Scenario:
    """Validate a scenario given as a dict (as read from TOML); raises :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"{source}: a scenario must be a table of sections, got {type(data).__name__}")
    try:
        return Scenario.model_validate(_prepare(data), strict=True)
    except ValidationError as err:
        raise ScenarioError(one_line(err, source)) from None


def _builtin_dir():
    return resources.files("pidac") / "paper" / "scenarios"


def builtin_names() -> list[str]:
    return sorted(p.name[:-5] for p in _builtin_dir().iterdir() if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    f = _builtin_dir() / f"{name}.toml"
    if not f.is_file():
        close = [n for n in builtin_names() if name.split("-")[0] in n][:3]
        hint = f"; did you mean {', '.join(close)}?" if close else "; see `pidac scenarios`"
        raise ScenarioError(f"unknown scenario {name!r}{hint}")
    return f.read_text()


def load_scenario(name_or_path: str | Path) -> Scenario:
    """A built-in scenario by name, or a TOML file by path."""
    s = str(name_or_path)
    if s.endswith(".toml") or "/" in s or Path(s).exists():
        p = Path(s)
        if p.is_dir():
            raise ScenarioError(f"{s}: is a folder, not a scenario file")
        if not p.is_file():
            raise ScenarioError(f"scenario file not found: {s}")
        try:
            raw = p.read_bytes()
            text = raw.decode("utf-8")
        except UnicodeDecodeError:
            raise ScenarioError(f"{s}: not a text file (invalid UTF-8)") from None
        except OSError as e:
            raise ScenarioError(f"{s}: cannot read: {e.strerror}") from None
        source = s
    else:
        text = builtin_text(s)
        source = s
    if not text.strip():
        raise ScenarioError(f"{source}: empty scenario file")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{source}: invalid TOML: {str(e).splitlines()[0]}") from None
    if not data:
        raise ScenarioError(f"{source}: empty scenario file (only comments, no keys)")
    sc = parse_scenario(data, source=source)
    sc._source = source
    return sc
