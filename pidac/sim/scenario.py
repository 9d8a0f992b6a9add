"""Scenarios: validated configuration of one closed-loop run, read from TOML files.

Every table and key is checked by pydantic: unknown keys, wrong types, non-finite numbers and
non-physical values are rejected with a one-line message naming the key
(:class:`ScenarioError`). Validation is strict: a string is not a number (``t_end = "15"`` is
an error, not 15 s), a number is not a boolean, a boolean is not a number; an integer is
accepted where a float is expected. Cross-field checks: cut-off frequencies below Nyquist, a
reference period of at least two samples, a start inside the divergence bound, finite base
parameters J1..J9, a log that fits in memory. Built-in scenarios live in
``pidac/paper/scenarios/*.toml`` (the paper's arm) and ``pidac/scenarios/*.toml`` (library
examples: URDF arms); ``pidac scenarios --show NAME`` prints one to copy and edit.

``[arm]`` is the paper arm's Table 1 (:class:`~pidac.models.paper_arm.ArmParams`) or, when it
has a ``robot`` or ``urdf`` key, a URDF arm (:class:`~pidac.models.urdf_config.UrdfArmConfig`,
whose section answers for the built :class:`~pidac.models.urdf_model.UrdfModel`); for a URDF
arm the reference is also checked against the URDF's position and velocity limits.
"""
from __future__ import annotations

import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (BaseModel, ConfigDict, Discriminator, Field, PrivateAttr, Tag, ValidationError,
                      model_validator)

from ..blocks.reference import ReferenceConfig
from ..control.config import ControllerConfig
from ..models.paper_arm import ArmParams
from ..models.urdf_config import UrdfArmConfig, check_posture, check_reference_limits, urdf_model
from .faults import FaultConfig
from .schema import section_model

__all__ = ["Scenario", "ScenarioError", "load_scenario", "builtin_names", "builtin_text",
           "parse_scenario"]


MAX_LOG_ROWS = 10_000_000   # ~1.4 GB of log arrays with σ̂


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message is one line and names the problem."""


class _M(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, strict=False)


class Simulation(_M):
    t_end: float = Field(15.0, gt=0, le=1e6, description="duration [s] (paper: 15)")
    dt: float = Field(2e-3, gt=0, le=0.1, description="sample period T [s] (paper: 2 ms)")
    substeps: int = Field(20, ge=1, le=10000, description="RK4 sub-steps per sample (20: 0.1 ms)")
    plant: Literal["native", "mujoco"] = "native"
    friction: Literal["tanh", "sign", "none", "frictionloss"] = Field(
        "tanh", description="Coulomb friction treatment in the plant ('frictionloss': MuJoCo only)")
    friction_eps: float = Field(1e-3, gt=0, le=1.0, description="ε of tanh(θ̇/ε) [rad/s]")
    angle_sum: Literal["identity", "libm"] = Field(
        "identity", description="native plant: cos(θ1+θ2) from the angle-sum identity with one sincos of "
        "θ1 and of θ2 (default, faster) or its own libm call ('libm': pidac 0.2's logs bit for bit)")
    mujoco_integrator: Literal["RK4", "Euler", "implicitfast"] = "RK4"
    bound: float = Field(2 * math.pi, gt=0, description="|θ| past this [rad] counts as divergence")
    initial_angle: tuple[float, ...] = Field((0.0, 0.0), description="θ(0) per joint [rad]; when not "
                                             "given, n zeros for an arm of n joints")
    initial_perturbation: float = Field(0.0, ge=0, le=0.1, description="seeded uniform start offset [rad]")
    seed: int = Field(0, ge=0)
    log_stride: int = Field(1, ge=1)


class Payload(_M):
    t: float = Field(ge=0, description="time of the change [s]")
    mp: float = Field(ge=0, le=100, description="new payload mass [kg]")


Arm = section_model(ArmParams)


class UrdfArm(section_model(UrdfArmConfig)):
    """``[arm]`` of a URDF arm: the keys of :class:`~pidac.models.urdf_config.UrdfArmConfig`;
    ``runtime()`` (and every attribute that is not a key: ``n``, ``with_payload`` ...) is the
    built :class:`~pidac.models.urdf_model.UrdfModel`, ``config()`` the dataclass."""

    def config(self) -> UrdfArmConfig:
        return super().runtime()

    def runtime(self):
        return urdf_model(self.config())


def _arm_kind(v) -> str:
    if isinstance(v, dict):
        return "[urdf]" if ("robot" in v or "urdf" in v) else "[paper]"
    return "[urdf]" if isinstance(v, UrdfArm) else "[paper]"


#: ``[arm]``: Table 1 or a URDF arm, told apart by the presence of ``robot`` / ``urdf``
AnyArm = Annotated[Annotated[Arm, Tag("[paper]")] | Annotated[UrdfArm, Tag("[urdf]")], Discriminator(_arm_kind)]
Reference = section_model(ReferenceConfig)
Controller = section_model(ControllerConfig)
Faults = section_model(FaultConfig)


class Scenario(_M):
    """One run, validated. ``source`` says where it was read from (a built-in name, a file, or
    "python"); copies made by :meth:`with_` say "<source> (modified)". The sections ``arm``,
    ``reference``, ``controller`` and ``faults`` are the parameter dataclasses'
    (:class:`~pidac.models.paper_arm.ArmParams`, :class:`~pidac.blocks.reference.ReferenceConfig`,
    :class:`~pidac.control.config.ControllerConfig`, :class:`~pidac.sim.faults.FaultConfig`);
    ``sc.controller.runtime()`` is the dataclass itself."""
    _source: str = PrivateAttr("python")
    name: str = Field("custom", min_length=1, max_length=100)
    description: str = ""
    figure: str = Field("", description="paper figure this reproduces, if any")
    variant: Literal["working", "printed", "study", "custom"] = "custom"
    simulation: Simulation = Simulation()
    arm: AnyArm = Arm()
    payload: list[Payload] = []
    reference: Reference = Reference()
    controller: Controller = Controller()
    faults: Faults = Faults()
    model: dict[str, Any] = Field(default_factory=dict, description=(
        "the controller's nominal arm where it differs from the plant: [arm] keys with the values "
        "the controller believes (empty: it knows [arm]); a model error that leaves the plant alone"))

    @property
    def controller_arm(self):
        """The ``[arm]`` section of the controller's nominal model: ``arm`` with ``model``'s keys
        replaced (``arm`` itself when ``model`` is empty)."""
        if not self.model:
            return self.arm
        return type(self.arm).model_validate({**self.arm.model_dump(), **self.model}, strict=True)

    @model_validator(mode="after")
    def _checks(self):
        if self.simulation.friction == "frictionloss" and self.simulation.plant != "mujoco":
            raise ValueError("simulation.friction = 'frictionloss' needs simulation.plant = 'mujoco'")
        times = [p.t for p in self.payload]
        if times != sorted(times):
            raise ValueError("payload: changes must be in time order")
        s, c = self.simulation, self.controller
        n = self.arm.n
        if self.model:
            fixed = sorted({"robot", "urdf", "payload_frame", "locked_joints", "locked_positions"} & set(self.model))
            if isinstance(self.arm, UrdfArm) and fixed:
                raise ValueError(f"model.{fixed[0]}: the controller's arm is the plant's URDF; [model] takes "
                                 "its parameters (mp, gravity, rotor_inertia, ...), not another description")
            try:
                believed = self.controller_arm
            except ValidationError as e:
                errs = e.errors()
                loc, msg = _loc(errs[0]), "; ".join(dict.fromkeys(_msg(x) for x in errs))
                raise ValueError(f"model: {msg}" if loc == "(top level)" else f"model.{loc}: {_msg(errs[0])}") from None
            if believed.n != n:
                raise ValueError(f"model: the controller's arm has {believed.n} joints, the plant {n}")
        if "initial_angle" not in s.model_fields_set and len(s.initial_angle) != n:
            # the default follows the arm: n zeros (the frozen section is replaced, not edited)
            s = s.model_copy(update={"initial_angle": (0.0,) * n})
            object.__setattr__(self, "simulation", s)
        if len(s.initial_angle) != n:
            raise ValueError(f"simulation.initial_angle needs one value per joint ({n}), got {list(s.initial_angle)}")
        c.runtime().check_joints(n)
        for name in ("amplitude", "period", "offset", "phase"):
            self.reference.runtime().per_joint(name, n)
        nyq = 0.5 / s.dt
        if not c.lpf_cutoff_hz < nyq:
            raise ValueError(f"controller.lpf_cutoff_hz = {c.lpf_cutoff_hz:g} Hz must be below the "
                             f"Nyquist frequency {nyq:g} Hz of simulation.dt = {s.dt:g} s")
        if c.identification.signals == "svf" and not c.identification.svf_cutoff_hz < nyq:
            raise ValueError(f"controller.identification.svf_cutoff_hz = {c.identification.svf_cutoff_hz:g} Hz "
                             f"must be below the Nyquist frequency {nyq:g} Hz")
        if self.reference.kind == "sine" and min(self.reference.per_joint("period", n)) < 2 * s.dt:
            raise ValueError(f"reference.period must be at least two samples (2 * simulation.dt = "
                             f"{2 * s.dt:g} s)")
        if max(abs(a) for a in s.initial_angle) >= s.bound:
            raise ValueError(f"simulation.initial_angle {list(s.initial_angle)} lies outside "
                             f"simulation.bound = {s.bound:g} rad")
        if isinstance(self.arm, UrdfArm):
            check_posture(self.arm.runtime(), s.initial_angle)
        if isinstance(self.arm, UrdfArm) and self.reference.kind == "sine":
            check_reference_limits(self.arm.runtime(), *_sampled_reference(self.reference.runtime(), n, s))
        for i, p in enumerate(self.payload):
            try:
                self.arm.with_payload(p.mp)
            except ValueError as e:
                raise ValueError(f"payload.{i}: {e}") from None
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
        """Where the scenario came from: the built-in name or the TOML path it was loaded from."""
        return self._source


def _sampled_reference(ref, n: int, s: Simulation):
    """θ_d and θ̇_d (N, n) of a sine/multi-sine reference at every sample of the run."""
    from ..blocks.reference import pack_reference, reference_into
    rp, tab, out = pack_reference(ref, n), np.zeros((0, 3, n)), np.zeros((3, n))
    k = max(1, round(s.t_end / s.dt))
    rows = np.empty((k, 2, n))
    for i in range(k):
        reference_into(rp, tab, i * s.dt, out)
        rows[i] = out[:2]
    return rows[:, 0], rows[:, 1]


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
    if len(errs) > 1 and errs[0]["type"] == "literal_error" and not isinstance(errs[0].get("input"), str):
        errs = errs[1:] + errs[:1]          # a list for a "word or values" field: say what is wrong in it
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


def _builtin_dirs():
    """The folders of the built-in scenarios: the paper's, then the library examples'."""
    root = resources.files("pidac")
    return (root / "paper" / "scenarios", root / "scenarios")


def _builtin_dir(name: str | None = None):
    """The folder holding built-in ``name`` (the paper's folder if none does)."""
    for d in _builtin_dirs():
        if name is not None and (d / f"{name}.toml").is_file():
            return d
    return _builtin_dirs()[0]


def builtin_names() -> list[str]:
    """The names of the built-in scenarios (``paper/scenarios/*.toml`` and ``scenarios/*.toml``
    without the suffix), sorted."""
    return sorted(p.name[:-5] for d in _builtin_dirs() if d.is_dir() for p in d.iterdir()
                  if p.name.endswith(".toml"))


def builtin_text(name: str) -> str:
    """The TOML text of the built-in scenario ``name``; an unknown name raises :class:`ScenarioError` with
    close matches."""
    f = _builtin_dir(name) / f"{name}.toml"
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
    base = Path(s).resolve().parent if source == s and Path(s).is_file() else Path(str(_builtin_dir(s)))
    sc = parse_scenario(_resolve_files(data, base), source=source)
    _check_samples(sc, source)
    sc._source = source
    return sc


def _resolve_files(data: dict, base: Path) -> dict:
    """``reference.file`` and ``arm.urdf`` made absolute, relative to the scenario file's folder."""
    for section, key in (("reference", "file"), ("arm", "urdf")):
        sec = data.get(section)
        if isinstance(sec, dict) and isinstance(sec.get(key), str) and sec[key]:
            f = Path(sec[key]).expanduser()
            data = {**data, section: {**sec, key: str(f if f.is_absolute() else (base / f).resolve())}}
    return data


def _check_samples(sc: "Scenario", source: str) -> None:
    """A samples reference is read and checked now: missing, malformed or too short is an error."""
    if sc.reference.kind != "samples":
        return
    from .trajectory import TrajectoryError, load_samples
    s = sc.simulation
    try:
        tab = load_samples(sc.reference.file, sc.arm.n, s.dt, max(1, int(round(s.t_end / s.dt))))
    except TrajectoryError as e:
        raise ScenarioError(f"{source}: reference.file: {e}") from None
    if isinstance(sc.arm, UrdfArm):
        try:
            check_reference_limits(sc.arm.runtime(), tab[:, 0], tab[:, 1], "reference.file")
        except ValueError as e:
            raise ScenarioError(f"{source}: {e}") from None
