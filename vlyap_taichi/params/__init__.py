"""Frozen, validated parameter objects; TOML presets and files; ``--set`` overrides.

Data flows one way: a :class:`Vehicle` (body, aero, drive, tyre coefficients) and a
:class:`Road` (friction ``mu``) are combined with the run settings (``delta``, ``vx``,
``v_eps``) into :class:`ModelParams`, whose :meth:`ModelParams.vector` is the flat float64
array the Taichi kernels read. Nothing here imports Taichi.

Tyre coefficients follow Bakker, Nyborg & Pacejka (1987), "Tyre modelling for use in vehicle
dynamics studies", SAE 870421: per tyre at the static load Fz [kN]; axle force = 2 x tyre force.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "ParameterError",
    "Vehicle",
    "Road",
    "AxleTyre",
    "Tyres",
    "ModelParams",
    "PARAM_NAMES",
    "PARAM_INDEX",
    "list_vehicles",
    "list_roads",
    "load_vehicle",
    "load_road",
    "vehicle_from_toml",
    "apply_overrides",
    "parse_set_options",
    "derive_tyres",
    "vehicle_to_toml",
    "OVERRIDABLE",
]


class ParameterError(ValueError):
    """A parameter set is malformed, incomplete or physically impossible (one-line message)."""


# ---------------------------------------------------------------------------------------------
# Vehicle
# ---------------------------------------------------------------------------------------------

#: flat name -> (TOML section path, key, index within a list or None, unit, description)
_SCHEMA: dict[str, tuple[tuple[str, ...], str, int | None, str, str]] = {
    "m": (("vehicle",), "m", None, "kg", "vehicle mass"),
    "Iz": (("vehicle",), "Iz", None, "kg*m^2", "yaw moment of inertia"),
    "lf": (("vehicle",), "lf", None, "m", "CG to front axle"),
    "lr": (("vehicle",), "lr", None, "m", "CG to rear axle"),
    "J": (("vehicle",), "J", None, "kg*m^2", "wheel spin inertia per axle"),
    "Re": (("vehicle",), "Re", None, "m", "effective wheel radius"),
    "g": (("vehicle",), "g", None, "m/s^2", "gravitational acceleration"),
    "rear_grip": (("vehicle",), "rear_grip", None, "-", "rear-axle grip factor (like mu)"),
    "rho": (("aero",), "rho", None, "kg/m^3", "air density"),
    "Cx": (("aero",), "Cx", None, "-", "longitudinal drag coefficient"),
    "Ax": (("aero",), "Ax", None, "m^2", "frontal area"),
    "Cy": (("aero",), "Cy", None, "-", "lateral drag coefficient"),
    "Ay": (("aero",), "Ay", None, "m^2", "lateral area"),
    "Tdf": (("drive",), "Tdf", None, "N*m", "front drive torque"),
    "Tdr": (("drive",), "Tdr", None, "N*m", "rear drive torque"),
    "lat_C": (("tyre", "lateral"), "C", None, "-", "lateral shape factor C"),
    "lon_C": (("tyre", "longitudinal"), "C", None, "-", "longitudinal shape factor C"),
    "rx1": (("tyre", "combined"), "rx1", None, "-", "combined slip r_x1 (eq. 8)"),
    "rx2": (("tyre", "combined"), "rx2", None, "-", "combined slip r_x2 (eq. 8)"),
    "ry1": (("tyre", "combined"), "ry1", None, "-", "combined slip r_y1 (eq. 8)"),
    "ry2": (("tyre", "combined"), "ry2", None, "-", "combined slip r_y2 (eq. 8)"),
}
for _k in range(8):
    _SCHEMA[f"lat_a{_k + 1}"] = (("tyre", "lateral"), "a", _k, "-", f"BNP lateral a{_k + 1}")
    _SCHEMA[f"lon_b{_k + 1}"] = (("tyre", "longitudinal"), "b", _k, "-", f"BNP longitudinal b{_k + 1}")

#: every name accepted by ``--set`` (plus the run-level names ``mu``, ``delta``, ``vx``, ``v_eps``)
OVERRIDABLE: tuple[str, ...] = tuple(_SCHEMA)

_POSITIVE = ("m", "Iz", "lf", "lr", "J", "Re", "g", "rear_grip", "lat_C", "lon_C")
_NONNEGATIVE = ("rho", "Cx", "Ax", "Cy", "Ay")


@dataclass(frozen=True)
class Vehicle:
    """Body, aero, drive and tyre coefficients of one vehicle (SI units, see ``_SCHEMA``)."""

    name: str
    description: str
    values: Mapping[str, float] = field(repr=False)

    def __post_init__(self) -> None:
        missing = [k for k in _SCHEMA if k not in self.values]
        if missing:
            raise ParameterError(f"vehicle '{self.name}': missing parameter(s): {', '.join(missing)}")
        unknown = [k for k in self.values if k not in _SCHEMA]
        if unknown:
            raise ParameterError(f"vehicle '{self.name}': unknown parameter(s): {', '.join(unknown)}")
        clean: dict[str, float] = {}
        for k, v in self.values.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"vehicle '{self.name}': parameter {k} must be a number, got {v!r}")
            v = float(v)
            if not math.isfinite(v):
                raise ParameterError(f"vehicle '{self.name}': parameter {k} must be finite, got {v}")
            clean[k] = v
        for k in _POSITIVE:
            if clean[k] <= 0:
                unit = _SCHEMA[k][3]
                raise ParameterError(
                    f"vehicle '{self.name}': {k} ({_SCHEMA[k][4]}, {unit}) must be > 0, got {clean[k]:g}"
                )
        for k in _NONNEGATIVE:
            if clean[k] < 0:
                raise ParameterError(f"vehicle '{self.name}': {k} must be >= 0, got {clean[k]:g}")
        object.__setattr__(self, "values", dict(clean))

    def __getitem__(self, key: str) -> float:
        return self.values[key]

    def replace(self, **changes: float) -> Vehicle:
        """A copy with some values changed (validated again)."""
        vals = dict(self.values)
        for k, v in changes.items():
            if k not in _SCHEMA:
                raise ParameterError(f"unknown parameter '{k}'; known: {', '.join(OVERRIDABLE)}")
            vals[k] = v
        return Vehicle(self.name, self.description, vals)


@dataclass(frozen=True)
class Road:
    """Road adhesion: D -> D*mu and B -> B/mu on both axles, both directions."""

    name: str
    mu: float
    description: str = ""

    def __post_init__(self) -> None:
        if not (isinstance(self.mu, (int, float)) and math.isfinite(self.mu) and self.mu > 0):
            raise ParameterError(f"road '{self.name}': mu must be a finite number > 0, got {self.mu!r}")


@dataclass(frozen=True)
class AxleTyre:
    """Magic-formula coefficients of one axle in one direction (axle force, x in rad or unit slip)."""

    B: float
    C: float
    D: float
    E: float


@dataclass(frozen=True)
class Tyres:
    """Derived per-axle magic-formula coefficients (eq. 4) for a vehicle on a road."""

    lat_front: AxleTyre
    lat_rear: AxleTyre
    lon_front: AxleTyre
    lon_rear: AxleTyre
    Fz_front: float  # N, static axle load
    Fz_rear: float

    def as_dict(self) -> dict[str, dict[str, float]]:
        return {k: dataclasses.asdict(getattr(self, k)) for k in ("lat_front", "lat_rear", "lon_front", "lon_rear")} | {
            "static_load_N": {"front": self.Fz_front, "rear": self.Fz_rear}
        }


def _bnp_lateral(C: float, a: list[float], Fz_kN: float) -> tuple[float, float, float, float]:
    D = a[0] * Fz_kN**2 + a[1] * Fz_kN
    BCD = a[2] * math.sin(a[3] * math.atan(a[4] * Fz_kN))  # N/deg
    B = BCD / (C * D) * 180.0 / math.pi  # 1/rad
    E = a[5] * Fz_kN**2 + a[6] * Fz_kN + a[7]
    return B, C, D, E


def _bnp_longitudinal(C: float, b: list[float], Fz_kN: float) -> tuple[float, float, float, float]:
    D = b[0] * Fz_kN**2 + b[1] * Fz_kN
    BCD = (b[2] * Fz_kN**2 + b[3] * Fz_kN) * math.exp(-b[4] * Fz_kN)  # N/%
    B = BCD / (C * D) * 100.0  # per unit slip
    E = b[5] * Fz_kN**2 + b[6] * Fz_kN + b[7]
    return B, C, D, E


def derive_tyres(vehicle: Vehicle, road: Road) -> Tyres:
    """Per-axle B, C, D, E from the BNP-1987 coefficients at the static loads, scaled by mu."""
    v = vehicle.values
    L = v["lf"] + v["lr"]
    Fzf = v["m"] * v["g"] * v["lr"] / L
    Fzr = v["m"] * v["g"] * v["lf"] / L
    a = [v[f"lat_a{k + 1}"] for k in range(8)]
    b = [v[f"lon_b{k + 1}"] for k in range(8)]
    out = {}
    for axle, Fz, grip in (("front", Fzf, 1.0), ("rear", Fzr, v["rear_grip"])):
        Fz_kN = Fz / 2.0 / 1000.0  # per tyre, kN
        scale = road.mu * grip
        for kind, fn, C, coef in (
            ("lat", _bnp_lateral, v["lat_C"], a),
            ("lon", _bnp_longitudinal, v["lon_C"], b),
        ):
            B, C_, D, E = fn(C, coef, Fz_kN)
            tyre = AxleTyre(B=B / scale, C=C_, D=2.0 * D * scale, E=E)
            if not (tyre.D > 0 and tyre.B > 0 and all(map(math.isfinite, (tyre.B, tyre.D, tyre.E)))):
                raise ParameterError(
                    f"vehicle '{vehicle.name}': derived {kind} {axle} tyre coefficients are not "
                    f"physical (B={tyre.B:g}, D={tyre.D:g}); check the tyre coefficients and loads"
                )
            out[f"{kind}_{axle}"] = tyre
    return Tyres(out["lat_front"], out["lat_rear"], out["lon_front"], out["lon_rear"], Fzf, Fzr)


# ---------------------------------------------------------------------------------------------
# TOML
# ---------------------------------------------------------------------------------------------


def _preset_dir() -> resources.abc.Traversable:
    return resources.files("vlyap_taichi.params").joinpath("presets")


def list_vehicles() -> list[str]:
    """Names of the shipped vehicle presets."""
    return sorted(
        p.name[: -len(".toml")] for p in _preset_dir().iterdir() if p.name.endswith(".toml") and p.name != "roads.toml"
    )


def _roads_table() -> dict[str, Any]:
    return tomllib.loads(_preset_dir().joinpath("roads.toml").read_text(encoding="utf-8"))


def list_roads() -> list[str]:
    """Names of the shipped road presets."""
    return list(_roads_table())


def load_road(name: str) -> Road:
    """A shipped road preset by name ('high', 'low')."""
    table = _roads_table()
    if name not in table:
        raise ParameterError(f"unknown road '{name}'; choose one of: {', '.join(table)}")
    entry = table[name]
    return Road(name=name, mu=float(entry["mu"]), description=entry.get("description", ""))


def _lookup(doc: Mapping[str, Any], path: tuple[str, ...]) -> Mapping[str, Any] | None:
    node: Any = doc
    for p in path:
        if not isinstance(node, Mapping) or p not in node:
            return None
        node = node[p]
    return node if isinstance(node, Mapping) else None


def vehicle_from_toml(doc: Mapping[str, Any], source: str, base: Vehicle | None = None) -> Vehicle:
    """Build a vehicle from a parsed TOML document; keys absent from it come from ``base``."""
    values: dict[str, Any] = dict(base.values) if base is not None else {}
    known_sections = {
        ("vehicle",),
        ("aero",),
        ("drive",),
        ("tyre", "lateral"),
        ("tyre", "longitudinal"),
        ("tyre", "combined"),
    }
    for key in doc:
        if key in ("name", "description", "base"):
            continue
        if key not in ("vehicle", "aero", "drive", "tyre"):
            raise ParameterError(f"{source}: unknown section or key '{key}'")
    tyre = doc.get("tyre", {})
    if isinstance(tyre, Mapping):
        for key in tyre:
            if key not in ("lateral", "longitudinal", "combined"):
                raise ParameterError(f"{source}: unknown section 'tyre.{key}'")
    for section in known_sections:
        table = _lookup(doc, section)
        if table is None:
            continue
        allowed = {k for k, (sec, key, _i, _u, _d) in _SCHEMA.items() if sec == section}
        allowed_keys = {_SCHEMA[k][1] for k in allowed}
        for key, val in table.items():
            if key not in allowed_keys:
                raise ParameterError(f"{source}: unknown parameter '{'.'.join(section)}.{key}'")
            if key in ("a", "b"):
                if not isinstance(val, list) or len(val) != 8:
                    raise ParameterError(f"{source}: '{'.'.join(section)}.{key}' must be a list of 8 numbers")
                for i, x in enumerate(val):
                    values[f"{'lat_a' if key == 'a' else 'lon_b'}{i + 1}"] = x
            else:
                flat = next(k for k in allowed if _SCHEMA[k][1] == key)
                values[flat] = val
    name = str(doc.get("name", base.name if base else Path(source).stem))
    desc = str(doc.get("description", base.description if base else ""))
    return Vehicle(name=name, description=desc, values=values)


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """A shipped preset by name, or a TOML parameter file by path.

    A file must give every parameter, unless it names ``base = "<preset>"``, in which case it
    only lists what it changes.
    """
    s = str(name_or_path)
    if s in list_vehicles() and not Path(s).suffix:
        text = _preset_dir().joinpath(f"{s}.toml").read_text(encoding="utf-8")
        return vehicle_from_toml(tomllib.loads(text), source=f"preset '{s}'")
    path = Path(s)
    if not path.suffix and not path.exists():
        raise ParameterError(f"unknown vehicle '{s}'; choose one of: {', '.join(list_vehicles())} or give a .toml file")
    if not path.is_file():
        raise ParameterError(f"parameter file not found: {path}")
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    base = None
    if "base" in doc:
        base = load_vehicle(str(doc["base"]))
    return vehicle_from_toml(doc, source=str(path), base=base)


def parse_set_options(items: list[str] | tuple[str, ...]) -> dict[str, float]:
    """Parse ``name=value`` strings (from ``--set``) into a dict of floats."""
    out: dict[str, float] = {}
    for item in items:
        if "=" not in item:
            raise ParameterError(f"--set expects name=value, got '{item}'")
        k, v = (s.strip() for s in item.split("=", 1))
        try:
            x = float(v)
        except ValueError:
            raise ParameterError(f"--set {k}: '{v}' is not a number") from None
        if not math.isfinite(x):
            raise ParameterError(f"--set {k}: value must be finite, got {v}")
        out[k] = x
    return out


def apply_overrides(vehicle: Vehicle, overrides: Mapping[str, float]) -> Vehicle:
    """A copy of ``vehicle`` with named values replaced (names as in :data:`OVERRIDABLE`)."""
    if not overrides:
        return vehicle
    for k in overrides:
        if k not in _SCHEMA:
            raise ParameterError(
                f"unknown parameter '{k}' in --set; known: {', '.join(OVERRIDABLE)}, mu, delta, vx, v_eps"
            )
    return vehicle.replace(**overrides)


def _fmt(x: float) -> str:
    return repr(float(x))


def vehicle_to_toml(vehicle: Vehicle) -> str:
    """A complete parameter file for ``vehicle`` (round-trips through :func:`load_vehicle`)."""
    v = vehicle.values
    lines = [
        "# vlyap parameter file (complete). Units: SI; see `vlyap params` for descriptions.",
        f'name = "{vehicle.name}"',
        f'description = "{vehicle.description}"',
        "",
    ]
    sections: dict[tuple[str, ...], list[str]] = {}
    for k, (sec, key, idx, unit, desc) in _SCHEMA.items():
        if idx is not None:
            continue
        sections.setdefault(sec, []).append(f"{key} = {_fmt(v[k])}  # {unit}, {desc}")
    sections[("tyre", "lateral")].append("a = [" + ", ".join(_fmt(v[f"lat_a{i + 1}"]) for i in range(8)) + "]")
    sections[("tyre", "longitudinal")].append("b = [" + ", ".join(_fmt(v[f"lon_b{i + 1}"]) for i in range(8)) + "]")
    for sec, body in sections.items():
        lines.append(f"[{'.'.join(sec)}]")
        lines.extend(body)
        lines.append("")
    return "\n".join(lines)


def describe_parameters() -> list[tuple[str, str, str]]:
    """(name, unit, description) for every overridable vehicle parameter."""
    return [(k, s[3], s[4]) for k, s in _SCHEMA.items()]


# ---------------------------------------------------------------------------------------------
# The flat vector read by the kernels
# ---------------------------------------------------------------------------------------------

PARAM_NAMES: tuple[str, ...] = (
    "m", "Iz", "lf", "lr", "J", "Re",
    "vx_fixed", "delta", "cos_d", "sin_d", "Tdf", "Tdr",
    "kx", "ky", "v_eps",
    "Bfy", "Cfy", "Dfy", "Efy", "Bry", "Cry", "Dry", "Ery",
    "Bfx", "Cfx", "Dfx", "Efx", "Brx", "Crx", "Drx", "Erx",
    "rx1", "rx2", "ry1", "ry2",
)  # fmt: skip
PARAM_INDEX: dict[str, int] = {k: i for i, k in enumerate(PARAM_NAMES)}


@dataclass(frozen=True)
class ModelParams:
    """Everything a vehicle model's right-hand side needs, validated.

    ``delta`` [rad] front-wheel steering angle; ``vx`` [m/s] the fixed longitudinal speed of the
    2-DOF model; ``v_eps`` [m/s] the low-speed floor of the slip denominators (0 = the paper's
    equations exactly).
    """

    vehicle: Vehicle
    road: Road
    delta: float = 0.0
    vx: float = 30.0
    v_eps: float = 0.0

    def __post_init__(self) -> None:
        for k in ("delta", "vx", "v_eps"):
            x = getattr(self, k)
            if not (isinstance(x, (int, float)) and math.isfinite(x)):
                raise ParameterError(f"{k} must be a finite number, got {x!r}")
        if abs(self.delta) >= math.pi / 2:
            raise ParameterError(f"delta must satisfy |delta| < pi/2 rad, got {self.delta:g}")
        if self.v_eps < 0:
            raise ParameterError(f"v_eps must be >= 0 m/s, got {self.v_eps:g}")

    @property
    def tyres(self) -> Tyres:
        return derive_tyres(self.vehicle, self.road)

    def vector(self) -> np.ndarray:
        """The flat float64 parameter vector in :data:`PARAM_NAMES` order."""
        v = self.vehicle.values
        t = self.tyres
        d: dict[str, float] = {
            "m": v["m"], "Iz": v["Iz"], "lf": v["lf"], "lr": v["lr"], "J": v["J"], "Re": v["Re"],
            "vx_fixed": self.vx, "delta": self.delta,
            "cos_d": math.cos(self.delta), "sin_d": math.sin(self.delta),
            "Tdf": v["Tdf"], "Tdr": v["Tdr"],
            "kx": 0.5 * v["rho"] * v["Cx"] * v["Ax"], "ky": 0.5 * v["rho"] * v["Cy"] * v["Ay"],
            "v_eps": self.v_eps,
            "rx1": v["rx1"], "rx2": v["rx2"], "ry1": v["ry1"], "ry2": v["ry2"],
        }  # fmt: skip
        for pre, tyre in (("fy", t.lat_front), ("ry", t.lat_rear), ("fx", t.lon_front), ("rx", t.lon_rear)):
            for c in "BCDE":
                d[f"{c}{pre}"] = getattr(tyre, c)
        return np.array([d[k] for k in PARAM_NAMES], dtype=np.float64)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready record of every value (for result metadata)."""
        return {
            "vehicle": {"name": self.vehicle.name, "description": self.vehicle.description, **self.vehicle.values},
            "road": {"name": self.road.name, "mu": self.road.mu},
            "delta": self.delta,
            "vx": self.vx,
            "v_eps": self.v_eps,
            "tyres": self.tyres.as_dict(),
        }
