"""The design space of ``deltahands design``: its YAML form and its fixed-dimension encoding.

A space is a YAML file (``default_space.yaml`` ships with the package) whose ``parameters``
override the default space's. Every design has the same parameters, whatever its finger
count: per-finger values exist for all six fingers (``f3.base_radius_mm``) and a finger
count masks the ones past it. Optuna's NSGA-II samples parameters that appear in only some
trials (conditional ones) independently, outside its genetic operators, so a fixed set of
names is what lets crossover and mutation act on every parameter.

``Space.suggest(trial)`` draws a design's parameters from an Optuna trial;
``Space.toml(params, name)`` writes them as a hand spec, which
``deltahands.HandSpec.from_toml`` validates like any other.
"""

from __future__ import annotations

import copy
import math
import os
from dataclasses import dataclass
from importlib import resources

import yaml

from ..errors import ConfigError, UnknownNameError

MAX_FINGERS = 6
#: Coupling patterns. `inner` shares one actuator among every inner leg (paper-9);
#: `outer` gives each pair of neighbouring fingers one actuator for their facing outer
#: legs (paper-5 is both); `free` lets each leg pick its own actuator or a shared one.
PATTERNS = ("independent", "inner", "outer", "inner_outer", "free")
GEOMETRY_MODES = ("per_finger", "shared")
SAMPLERS = ("nsga2", "tpe")
#: Parameters and their kinds: "int" and "float" take a number or a range, "patterns" a
#: list of patterns, "count" a fixed integer.
PARAMETERS = {
    "fingers": "int",
    "finger_spacing": "float",
    "first_angle_deg": "float",
    "palm_radius_mm": "float",
    "base_radius_mm": "float",
    "ee_radius_mm": "float",
    "link_length_mm": "float",
    "stroke_mm": "float",
    "coupling": "patterns",
    "shared_actuators": "count",
}
PER_FINGER = ("base_radius_mm", "ee_radius_mm", "link_length_mm")
TOP_KEYS = ("name", "parameters", "geometry", "objectives", "sampler")
RANGE_KEYS = ("low", "high", "step")
SAMPLER_KEYS = {"nsga2": ("name", "population_size"), "tpe": ("name", "n_startup_trials")}
#: What every design keeps from the paper's hands (docs/hands.md): the tip, the mount
#: and the recorded coupling link length.
TIP = {"radius": 0.006, "offset": [0.0, -0.003, 0.012]}
MOUNT = {"position": [0.0, 0.0, 0.12], "rpy": [math.pi, 0.0, 0.0]}
COUPLING_LINK_LENGTH = 0.02


def default_space_path() -> str:
    return str(resources.files("deltahands.design").joinpath("default_space.yaml"))


def _read_yaml(source) -> dict:
    try:
        if isinstance(source, dict):
            return copy.deepcopy(source)
        if isinstance(source, (str, os.PathLike)) and os.path.isfile(source):
            with open(source) as f:
                data = yaml.safe_load(f)
        else:
            data = yaml.safe_load(source)
    except yaml.YAMLError as e:
        raise ConfigError(f"space: not valid YAML: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"space: expected a mapping with keys {', '.join(TOP_KEYS)}, got {type(data).__name__}")
    return data


@dataclass(frozen=True)
class Range:
    low: float
    high: float
    step: float | None = None


@dataclass
class Design:
    """A decoded design: what the hand TOML is written from."""

    fingers: int
    angles_deg: list[float]
    palm_radius_mm: float
    geometries_mm: list[tuple[float, float, float]]  # (D_b, D_e, D_l) per finger
    stroke_mm: float
    topology: list[list[int]]  # actuator of legs 0 (inner), 1, 2, per finger

    @property
    def num_actuators(self) -> int:
        return len({a for f in self.topology for a in f})


class Space:
    """A validated design space (see the module docstring and docs/design.md)."""

    def __init__(self, data: dict, source: str = "<dict>"):
        from .objectives import check_objectives  # objectives import this module

        self.source = source
        self.name = str(data.get("name", "design"))
        self.parameters: dict = data["parameters"]
        self.geometry: str = data["geometry"]
        self.objectives: list[str] = check_objectives(data["objectives"])
        self.sampler: dict = data["sampler"]
        self.data = data

    # -- encoding -------------------------------------------------------------------------

    def names(self) -> list[str]:
        """Every Optuna parameter name, in the order they are suggested."""
        out = []
        for name, value in self.parameters.items():
            if name in PER_FINGER and self.geometry == "per_finger":
                out += [f"f{k}.{name}" for k in range(MAX_FINGERS)] if isinstance(value, Range) else []
            elif isinstance(value, Range) or (name == "coupling" and len(value) > 1):
                out.append(name)
        if "free" in self.parameters["coupling"]:
            out += [f"f{k}.leg{i}" for k in range(MAX_FINGERS) for i in range(3)]
        return out

    def suggest(self, trial) -> dict:
        """All of a design's parameters, drawn from an Optuna trial (fixed ones included)."""
        params = {}
        for name, value in self.parameters.items():
            keys = (
                [f"f{k}.{name}" for k in range(MAX_FINGERS)]
                if name in PER_FINGER and self.geometry == "per_finger"
                else [name]
            )
            for key in keys:
                if isinstance(value, Range):
                    if PARAMETERS[name] == "int":
                        params[key] = trial.suggest_int(key, int(value.low), int(value.high))
                    else:
                        params[key] = trial.suggest_float(key, value.low, value.high, step=value.step)
                elif name == "coupling":
                    params[key] = trial.suggest_categorical(key, list(value)) if len(value) > 1 else value[0]
                else:
                    params[key] = value
        if "free" in self.parameters["coupling"]:
            for k in range(MAX_FINGERS):
                for i in range(3):
                    # 0: the leg's own actuator; j >= 1: shared actuator j.
                    params[f"f{k}.leg{i}"] = trial.suggest_int(
                        f"f{k}.leg{i}", 0, int(self.parameters["shared_actuators"])
                    )
        return params

    def decode(self, params: dict) -> Design:
        n = int(params["fingers"])
        spacing = float(params["finger_spacing"]) * 360.0 / n
        angles = [(float(params["first_angle_deg"]) + k * spacing) % 360.0 for k in range(n)]

        def geo(k, name):
            return float(params[f"f{k}.{name}"] if self.geometry == "per_finger" else params[name])

        geometries = [tuple(geo(k, g) for g in PER_FINGER) for k in range(n)]
        pattern = params["coupling"]
        legs = [[int(params[f"f{k}.leg{i}"]) for i in range(3)] for k in range(n)] if pattern == "free" else None
        return Design(
            n,
            angles,
            float(params["palm_radius_mm"]),
            geometries,
            float(params["stroke_mm"]),
            topology(pattern, n, legs),
        )

    def toml(self, params: dict, name: str) -> str:
        """The hand spec of a design, as TOML text (not yet validated)."""
        return design_toml(self.decode(params), name)

    def to_yaml(self) -> str:
        """The space as YAML, every parameter explicit (stored with a study)."""
        out = copy.deepcopy(self.data)
        for k, v in out["parameters"].items():
            if isinstance(v, Range):
                out["parameters"][k] = {"low": v.low, "high": v.high, **({"step": v.step} if v.step else {})}
            elif isinstance(v, tuple):
                out["parameters"][k] = list(v)
        return yaml.safe_dump(out, sort_keys=False)


def topology(pattern: str, n: int, legs=None) -> list[list[int]]:
    """The actuator of each finger's legs (inner, 1, 2) for a coupling pattern.

    Shared actuators are numbered first (the inner one, then the outer ring), then each
    finger's own ones leg by leg, so that the patterns give the presets' numbering exactly:
    ``inner`` on four fingers is paper-9's ``[0, 1, 2], [0, 3, 4], ...`` and
    ``inner_outer`` paper-5's ``[0, 4, 1], [0, 1, 2], ...``. ``free`` takes ``legs``, per
    finger three labels (0: its own actuator, j >= 1: shared actuator j; a label the finger
    already used counts as 0), and numbers the actuators in the order the legs first use
    them. ``outer`` on one finger puts two legs on one actuator, which validation refuses.
    """
    if pattern not in PATTERNS:
        raise UnknownNameError(
            f"unknown coupling pattern `{pattern}` (parameter `coupling`); allowed: {', '.join(PATTERNS)}"
        )
    if pattern == "free":
        if legs is None or len(legs) != n:
            raise ConfigError("coupling: the free pattern needs three leg labels per finger")
        numbers: dict = {}
        out = []
        for k, f in enumerate(legs):
            row: list[int] = []
            for i, label in enumerate(f):
                key = ("shared", label) if label > 0 else ("own", k, i)
                if key in numbers and numbers[key] in row:
                    # A second leg of this finger on the same shared actuator: the leg gets
                    # its own instead, so that a free draw is always a valid incidence.
                    key = ("own", k, i)
                row.append(numbers.setdefault(key, len(numbers)))
            out.append(row)
        return out
    nxt = 0
    inner = ring = None
    if pattern in ("inner", "inner_outer"):
        inner, nxt = 0, 1
    if pattern in ("outer", "inner_outer"):
        ring, nxt = list(range(nxt, nxt + n)), nxt + n
    out = []
    for k in range(n):
        row = [inner, ring[(k - 1) % n] if ring else None, ring[k] if ring else None]
        for i in range(3):
            if row[i] is None:
                row[i], nxt = nxt, nxt + 1
        out.append(row)
    return out


def _num(x: float) -> str:
    return repr(float(x))


def design_toml(d: Design, name: str) -> str:
    """The TOML text of a decoded design (lengths to metres, angles to radians)."""
    mm = lambda v: v / 1000.0
    b0, e0, l0 = d.geometries_mm[0]
    lines = [f'name = "{name}"', f"num_actuators = {d.num_actuators}", "", "[geometry]"]
    lines += [
        f"base_radius = {_num(mm(b0))}",
        f"ee_radius = {_num(mm(e0))}",
        f"link_length = {_num(mm(l0))}",
        f"stroke = {_num(mm(d.stroke_mm))}",
    ]
    lines += ["", "[tip]", f"radius = {_num(TIP['radius'])}", f"offset = [{', '.join(map(_num, TIP['offset']))}]"]
    lines += [
        "",
        "[layout]",
        f"radius = {_num(mm(d.palm_radius_mm))}",
        f"coupling_link_length = {_num(COUPLING_LINK_LENGTH)}",
    ]
    lines += [
        "",
        "[mount]",
        f"position = [{', '.join(map(_num, MOUNT['position']))}]",
        f"rpy = [{', '.join(map(_num, MOUNT['rpy']))}]",
    ]
    for k in range(d.fingers):
        lines += ["", "[[fingers]]", f"angle = {_num(math.radians(d.angles_deg[k]))}", f"actuators = {d.topology[k]}"]
        if d.geometries_mm[k] != d.geometries_mm[0]:
            b, e, l = d.geometries_mm[k]  # noqa: E741 (base, end-effector, link)
            lines += ["", "[fingers.geometry]", f"base_radius = {_num(mm(b))}", f"ee_radius = {_num(mm(e))}"]
            lines += [f"link_length = {_num(mm(l))}", f"stroke = {_num(mm(d.stroke_mm))}"]
    return "\n".join(lines) + "\n"


# -- loading and validation ---------------------------------------------------------------


def load_space(source=None) -> Space:
    """A space from a YAML path, YAML text or a dict; None for the shipped default.

    Its ``parameters`` override the default space's one by one; the other keys replace
    the default's. Raises ``ConfigError`` naming the field for unknown keys or parameters,
    empty or out-of-range ranges, unknown patterns, samplers or objectives.
    """
    default = _read_yaml(default_space_path())
    if source is None:
        data, where = default, default_space_path()
    else:
        user = _read_yaml(source)
        where = str(source) if isinstance(source, (str, os.PathLike)) and os.path.isfile(source) else "<yaml>"
        unknown = sorted(set(user) - set(TOP_KEYS))
        if unknown:
            raise ConfigError(f"space: unknown key `{unknown[0]}`; allowed: {', '.join(TOP_KEYS)}")
        params = user.get("parameters") or {}
        if not isinstance(params, dict):
            raise ConfigError("space.parameters: expected a mapping of parameter names to values or ranges")
        data = {**default, **{k: v for k, v in user.items() if k != "parameters"}}
        data["parameters"] = {**default["parameters"], **params}
    return Space(_check(data), where)


def _check(data: dict) -> dict:
    params = data["parameters"]
    unknown = [k for k in params if k not in PARAMETERS]
    if unknown:
        raise ConfigError(f"space.parameters.{unknown[0]}: unknown parameter; allowed: {', '.join(PARAMETERS)}")
    checked = {}
    for name, kind in PARAMETERS.items():
        checked[name] = _check_parameter(name, kind, params[name])
    data = dict(data, parameters=checked)
    if data.get("geometry") not in GEOMETRY_MODES:
        raise ConfigError(f"space.geometry: expected one of {', '.join(GEOMETRY_MODES)}, got {data.get('geometry')!r}")
    objectives = data.get("objectives")
    if not isinstance(objectives, list) or not objectives:
        raise ConfigError("space.objectives: expected a non-empty list of objective names")
    data["sampler"] = _check_sampler(data.get("sampler"))
    return data


def _check_parameter(name: str, kind: str, value):
    field = f"space.parameters.{name}"
    if kind == "patterns":
        value = [value] if isinstance(value, str) else value
        if not isinstance(value, list) or not value:
            raise ConfigError(f"{field}: expected a non-empty list of patterns from {', '.join(PATTERNS)}")
        bad = [p for p in value if p not in PATTERNS]
        if bad:
            raise UnknownNameError(f"{field}: unknown coupling pattern `{bad[0]}`; allowed: {', '.join(PATTERNS)}")
        if len(set(value)) != len(value):
            raise ConfigError(f"{field}: a pattern is listed twice: {value}")
        return tuple(value)
    if kind == "count":
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 3 * MAX_FINGERS:
            raise ConfigError(f"{field}: expected a fixed integer in 1..={3 * MAX_FINGERS}, got {value!r}")
        return value
    if isinstance(value, dict):
        extra = [k for k in value if k not in RANGE_KEYS]
        if extra:
            raise ConfigError(f"{field}.{extra[0]}: unknown range key; allowed: {', '.join(RANGE_KEYS)}")
        if "low" not in value or "high" not in value:
            raise ConfigError(f"{field}: a range needs both low and high, got {value}")
        low, high, step = value["low"], value["high"], value.get("step")
        for key, v in (("low", low), ("high", high)) + ((("step", step),) if step is not None else ()):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"{field}.{key}: expected a finite number, got {v!r}")
        if not low < high:
            raise ConfigError(
                f"{field}: empty range [{low}, {high}]; low must be below high (a number fixes the value)"
            )
        if step is not None:
            if step <= 0 or kind == "int":
                raise ConfigError(f"{field}.step: expected a positive step for a float range, got {step!r}")
            if abs((high - low) / step - round((high - low) / step)) > 1e-9:
                raise ConfigError(f"{field}.step: {step} does not divide the range [{low}, {high}]")
        r = Range(float(low), float(high), float(step) if step is not None else None)
        _check_bounds(field, kind, name, r.low, r.high)
        return r
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{field}: expected a number or a range {{low: L, high: H}}, got {value!r}")
    _check_bounds(field, kind, name, value, value)
    return value


def _check_bounds(field, kind, name, low, high):
    if kind == "int" and (low != int(low) or high != int(high)):
        raise ConfigError(f"{field}: expected integers, got {low} to {high}")
    if name == "fingers" and not (1 <= low and high <= MAX_FINGERS):
        raise ConfigError(f"{field}: allowed 1..={MAX_FINGERS} fingers, got {low} to {high}")
    if name == "finger_spacing" and not (0 < low and high <= 1):
        raise ConfigError(f"{field}: a fraction of 360/N degrees, allowed (0, 1], got {low} to {high}")
    if name.endswith("_mm") and low <= 0:
        raise ConfigError(f"{field}: a length must be > 0 mm, got {low}")


def _check_sampler(s) -> dict:
    s = {"name": s} if isinstance(s, str) else s
    if not isinstance(s, dict) or s.get("name") not in SAMPLERS:
        got = s.get("name") if isinstance(s, dict) else s
        raise ConfigError(f"space.sampler.name: expected one of {', '.join(SAMPLERS)}, got {got!r}")
    allowed = SAMPLER_KEYS[s["name"]]
    extra = [k for k in s if k not in allowed]
    if extra:
        raise ConfigError(f"space.sampler.{extra[0]}: unknown key for {s['name']}; allowed: {', '.join(allowed)}")
    for k in allowed[1:]:
        v = s.get(k)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 2):
            raise ConfigError(f"space.sampler.{k}: expected an integer >= 2, got {v!r}")
    return dict(s)
