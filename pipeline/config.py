"""The hexpath configuration: one frozen, typed value read from TOML, every key with a default.

Sections and keys are exactly design.md section 6 (plus the map topics, cloud processing, replay
and output switches). Validation is strict: an unknown section or key, a value of the wrong type
or an impossible value raises :class:`ConfigError` naming the key (``planner.w_kappa``). The
dataclasses validate themselves, so a :class:`Config` built in Python is checked the same way as
one read from a file.

``r_c = "auto"`` resolves to ``r_min / 3.329`` (the c3 model's limit, design.md section 4) and
``sample_spacing = "auto"`` to ``r_c / 4``; :meth:`Config.to_dict` gives the resolved values that
every output records.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Mapping, Sequence

from planner.derived_model import AUTO_RATIO_LIMIT

__all__ = [
    "AUTO",
    "COST_TABLE_NAMES",
    "HEURISTICS",
    "MODEL_LIMITS",
    "Config",
    "ConfigError",
    "GridConfig",
    "MapConfig",
    "OutputConfig",
    "PlannerConfig",
    "ReplayConfig",
    "SmootherConfig",
    "VehicleConfig",
    "dump_defaults",
    "format_toml",
    "load_config",
    "parse_override",
]

#: The value of keys that hexpath derives from others (r_c, sample_spacing, topics found by type).
AUTO = "auto"

#: Largest r_min / r_c each search model supports (design.md section 4; the unconstrained baseline
#: ignores curvature, so it has no limit).
#: Largest r_min / r_c each model serves; "auto" = the paper's c3 up to 3.329, derived windows beyond.
MODEL_LIMITS: dict[str, float] = {"c3": 3.329, "auto": AUTO_RATIO_LIMIT, "unconstrained": math.inf}

#: Named cost tables (Table II of the paper, plus the one computed by our own smoother).
COST_TABLE_NAMES = ("ribbon", "adapted_ribbon", "curvature_penalty", "computed")
HEURISTICS = ("euclidean", "obstacle_aware")
UNKNOWN_POLICIES = ("occupied", "free")
GROUND_MODELS = ("ransac", "none")
N_PRIMITIVES = 9

# Relative slack on r_min / r_c so that the "auto" r_c (exactly at the limit) never fails by rounding.
_RATIO_SLACK = 1e-9


class ConfigError(ValueError):
    """An unusable configuration; ``key`` is the dotted key at fault (``"planner.w_kappa"``) or None."""

    def __init__(self, message: str, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key


# --------------------------------------------------------------------------------------------
# value checks (each names the key it checks)


def _number(key: str, value: Any, *, minimum: float | None = None, strict: bool = True) -> float:
    """A finite real number (int or float, not bool) >= / > ``minimum``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{key} must be a number, got {value!r}", key)
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{key} must be finite, got {value!r}", key)
    if minimum is not None and (v <= minimum if strict else v < minimum):
        op = ">" if strict else ">="
        raise ConfigError(f"{key} must be {op} {minimum:g}, got {value!r}", key)
    return v


def _number_or_auto(key: str, value: Any) -> float | str:
    if value == AUTO:
        return AUTO
    if isinstance(value, str):
        raise ConfigError(f"{key} must be a positive number or \"auto\", got {value!r}", key)
    return _number(key, value, minimum=0.0)


def _integer(key: str, value: Any, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{key} must be an integer, got {value!r}", key)
    if value < minimum:
        raise ConfigError(f"{key} must be >= {minimum}, got {value!r}", key)
    return value


def _boolean(key: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{key} must be true or false, got {value!r}", key)
    return value


def _string(key: str, value: Any) -> str:
    if not isinstance(value, str):
        raise ConfigError(f"{key} must be a string, got {value!r}", key)
    return value


def _choice(key: str, value: Any, choices: Sequence[str]) -> str:
    _string(key, value)
    if value not in choices:
        raise ConfigError(f"{key} must be one of {', '.join(choices)}, got {value!r}{_suggest(value, choices)}", key)
    return value


def _topic(key: str, value: Any) -> str:
    _string(key, value)
    if not value:
        raise ConfigError(f"{key} must be a topic name or \"auto\", got an empty string", key)
    return value


def _suggest(word: str, choices: Sequence[str]) -> str:
    close = difflib.get_close_matches(str(word), list(choices), n=1)
    return f" (did you mean {close[0]}?)" if close else ""


def _cost_table(key: str, value: Any) -> str | tuple[float, ...]:
    """A table name, or 9 non-negative costs by primitive ID 1..9 (a list, or a table "1".."9")."""
    if isinstance(value, str):
        return _choice(key, value, COST_TABLE_NAMES)
    if isinstance(value, Mapping):
        ids = [str(i) for i in range(1, N_PRIMITIVES + 1)]
        extra = sorted(set(map(str, value)) - set(ids))
        missing = [i for i in ids if i not in {str(k) for k in value}]
        if extra or missing:
            raise ConfigError(
                f"{key} as a table needs exactly the primitive IDs 1..9 as keys"
                + (f"; unknown {', '.join(extra)}" if extra else "")
                + (f"; missing {', '.join(missing)}" if missing else ""),
                key,
            )
        by_id = {str(k): v for k, v in value.items()}
        value = [by_id[i] for i in ids]
    if isinstance(value, (list, tuple)):
        if len(value) != N_PRIMITIVES:
            raise ConfigError(f"{key} needs {N_PRIMITIVES} costs (primitive IDs 1..9), got {len(value)}", key)
        return tuple(_number(f"{key}.{i + 1}", v, minimum=0.0, strict=False) for i, v in enumerate(value))
    raise ConfigError(f"{key} must be a table name or 9 costs, got {value!r}", key)


# --------------------------------------------------------------------------------------------
# sections


@dataclass(frozen=True)
class VehicleConfig:
    """``[vehicle]``: minimum turning radius ``r_min`` (m) and footprint radius (m, inflation)."""

    r_min: float = 5.0
    footprint_radius: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_min", _number("vehicle.r_min", self.r_min, minimum=0.0))
        object.__setattr__(
            self,
            "footprint_radius",
            _number("vehicle.footprint_radius", self.footprint_radius, minimum=0.0, strict=False),
        )


@dataclass(frozen=True)
class GridConfig:
    """``[grid]``: cell apothem ``r_c`` (m, or "auto" = r_min / 3.329) and layout rotation (deg)."""

    r_c: float | str = AUTO
    rotation_deg: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_c", _number_or_auto("grid.r_c", self.r_c))
        object.__setattr__(self, "rotation_deg", _number("grid.rotation_deg", self.rotation_deg))


@dataclass(frozen=True)
class MapConfig:
    """``[map]``: how unknown space counts, which topics and frames to read, cloud processing.

    Topics set to "auto" are found by message type (the map from an OccupancyGrid topic, else
    point clouds, else laser scans; name at most one of the three). ``voxel_m`` is the voxel size of cloud
    downsampling; ``ground`` "ransac" fits the ground plane and keeps the points ``height_min``..
    ``height_max`` metres above it as obstacles, "none" takes every point as an obstacle (clouds
    that are obstacle-only already).
    """

    unknown: str = "occupied"
    map_topic: str = AUTO
    cloud_topic: str = AUTO
    scan_topic: str = AUTO
    goal_topic: str = "/goal_pose"
    odom_topic: str = AUTO
    map_frame: str = "map"
    base_frame: str = "base_link"
    voxel_m: float = 0.05
    ground: str = "ransac"
    height_min: float = 0.2
    height_max: float = 2.0
    outlier_removal: bool = False

    def __post_init__(self) -> None:
        _choice("map.unknown", self.unknown, UNKNOWN_POLICIES)
        for name in ("map_topic", "cloud_topic", "scan_topic", "goal_topic", "odom_topic", "map_frame", "base_frame"):
            _topic(f"map.{name}", getattr(self, name))
        object.__setattr__(self, "voxel_m", _number("map.voxel_m", self.voxel_m, minimum=0.0))
        _choice("map.ground", self.ground, GROUND_MODELS)
        object.__setattr__(self, "height_min", _number("map.height_min", self.height_min))
        object.__setattr__(self, "height_max", _number("map.height_max", self.height_max))
        if self.height_max <= self.height_min:
            raise ConfigError(
                f"map.height_max ({self.height_max:g}) must be above map.height_min ({self.height_min:g})",
                "map.height_max",
            )
        _boolean("map.outlier_removal", self.outlier_removal)
        named = [f"map.{n}_topic" for n in ("map", "cloud", "scan") if getattr(self, f"{n}_topic") != AUTO]
        if len(named) > 1:
            raise ConfigError(f"name at most one map source: {' and '.join(named)} are both set", named[1])

    def topic(self, name: str) -> str | None:
        """The topic ``name`` ("map", "cloud", "scan", "goal", "odom"), None when found by type."""
        value = getattr(self, f"{name}_topic")
        return None if value == AUTO else value


@dataclass(frozen=True)
class PlannerConfig:
    """``[planner]``: search model, cost weights, cost table (name or 9 costs), heuristic, timeout (s)."""

    model: str = "auto"  # the paper's c3 at r_min / r_c <= 3.329 (the default r_c), derived windows below
    w_n: float = 1.0
    w_kappa: float = 5.0
    cost_table: str | tuple[float, ...] = "curvature_penalty"
    heuristic: str = "obstacle_aware"
    timeout_s: float = 10.0

    def __post_init__(self) -> None:
        _choice("planner.model", self.model, tuple(MODEL_LIMITS))
        object.__setattr__(self, "w_n", _number("planner.w_n", self.w_n, minimum=0.0))
        object.__setattr__(self, "w_kappa", _number("planner.w_kappa", self.w_kappa, minimum=0.0, strict=False))
        object.__setattr__(self, "cost_table", _cost_table("planner.cost_table", self.cost_table))
        _choice("planner.heuristic", self.heuristic, HEURISTICS)
        object.__setattr__(self, "timeout_s", _number("planner.timeout_s", self.timeout_s, minimum=0.0))

    @property
    def cost_table_arg(self) -> str | dict[int, float]:
        """The cost table as the planner takes it: a name, or {primitive ID: cost}."""
        if isinstance(self.cost_table, str):
            return self.cost_table
        return {i + 1: c for i, c in enumerate(self.cost_table)}


@dataclass(frozen=True)
class SmootherConfig:
    """``[smoother]``: spacing (m) of the smooth path's samples, "auto" = r_c / 4."""

    sample_spacing: float | str = AUTO

    def __post_init__(self) -> None:
        object.__setattr__(self, "sample_spacing", _number_or_auto("smoother.sample_spacing", self.sample_spacing))


@dataclass(frozen=True)
class ReplayConfig:
    """``[replay]``: replan after every N accumulated point clouds / scans (OccupancyGrids: each)."""

    every_n_clouds: int = 5

    def __post_init__(self) -> None:
        _integer("replay.every_n_clouds", self.every_n_clouds, minimum=1)


@dataclass(frozen=True)
class OutputConfig:
    """``[output]``: which outputs to write besides the plan JSON (always written)."""

    rerun: bool = True
    mcap: bool = True
    png: bool = False

    def __post_init__(self) -> None:
        for name in ("rerun", "mcap", "png"):
            _boolean(f"output.{name}", getattr(self, name))


_SECTIONS: dict[str, type] = {
    "vehicle": VehicleConfig,
    "grid": GridConfig,
    "map": MapConfig,
    "planner": PlannerConfig,
    "smoother": SmootherConfig,
    "replay": ReplayConfig,
    "output": OutputConfig,
}


@dataclass(frozen=True)
class Config:
    """The whole configuration; checks the cross-key constraints (r_min / r_c within the model)."""

    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    grid: GridConfig = field(default_factory=GridConfig)
    map: MapConfig = field(default_factory=MapConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    smoother: SmootherConfig = field(default_factory=SmootherConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def __post_init__(self) -> None:
        for name, cls in _SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"[{name}] must be a {cls.__name__}, got {getattr(self, name)!r}", name)
        limit = MODEL_LIMITS[self.planner.model]
        ratio = self.vehicle.r_min / self.r_c
        if ratio > limit * (1 + _RATIO_SLACK):
            raise ConfigError(
                f"grid.r_c = {self.r_c:g} m is too small for vehicle.r_min = {self.vehicle.r_min:g} m: "
                f"r_min / r_c = {ratio:.4g} exceeds the {self.planner.model} model's limit {limit:g} "
                f"(use r_c >= {self.vehicle.r_min / limit:.4g} or \"auto\")",
                "grid.r_c",
            )

    @property
    def r_c(self) -> float:
        """The resolved cell apothem (m)."""
        if self.grid.r_c == AUTO:
            return self.vehicle.r_min / MODEL_LIMITS["c3"]
        return float(self.grid.r_c)

    @property
    def rotation_rad(self) -> float:
        return math.radians(self.grid.rotation_deg)

    @property
    def sample_spacing(self) -> float:
        """The resolved smoother sample spacing (m)."""
        if self.smoother.sample_spacing == AUTO:
            return self.r_c / 4.0
        return float(self.smoother.sample_spacing)

    # ---- construction

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Config":
        """From nested mappings as TOML gives them; unknown sections / keys are errors."""
        if not isinstance(data, Mapping):
            raise ConfigError(f"a config must be a table of sections, got {data!r}")
        sections: dict[str, Any] = {}
        for name, body in data.items():
            if name not in _SECTIONS:
                raise ConfigError(f"unknown section [{name}]{_suggest(name, tuple(_SECTIONS))}", name)
            if not isinstance(body, Mapping):
                raise ConfigError(f"[{name}] must be a table of keys, got {body!r}", name)
            cls_ = _SECTIONS[name]
            known = [f.name for f in fields(cls_)]
            for key in body:
                if key not in known:
                    raise ConfigError(f"unknown key {name}.{key}{_suggest(key, known)}", f"{name}.{key}")
            sections[name] = cls_(**body)
        return cls(**sections)

    @classmethod
    def from_toml(cls, text: str, *, source: str = "<config>") -> "Config":
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{source}: not valid TOML: {exc}") from None
        return cls.from_dict(data)

    def with_overrides(self, overrides: Sequence[str]) -> "Config":
        """Apply ``section.key=value`` strings in order (see :func:`parse_override`)."""
        data = self.as_raw_dict()
        for text in overrides:
            section, key, value = parse_override(text)
            data.setdefault(section, {})[key] = value
        return Config.from_dict(data)

    # ---- views

    def as_raw_dict(self) -> dict[str, dict[str, Any]]:
        """Every key as configured ("auto" kept); parses back to an equal Config."""
        out: dict[str, dict[str, Any]] = {}
        for name in _SECTIONS:
            section = getattr(self, name)
            out[name] = {f.name: _plain(getattr(section, f.name)) for f in fields(section)}
        return out

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every key resolved ("auto" replaced by the value used), for recording with outputs."""
        out = self.as_raw_dict()
        out["grid"]["r_c"] = self.r_c
        out["smoother"]["sample_spacing"] = self.sample_spacing
        return out


def _plain(value: Any) -> Any:
    """Tuples (inline cost tables) as {"1": cost, ...} tables, as a TOML file writes them."""
    if isinstance(value, tuple):
        return {str(i + 1): v for i, v in enumerate(value)}
    return value


def parse_override(text: str) -> tuple[str, str, Any]:
    """``"section.key=value"`` -> (section, key, value); the value in TOML syntax (``3``, ``true``,
    ``"x"``, ``[0, 0.1, ...]``), or the raw text as a string when it is not valid TOML."""
    if "=" not in text:
        raise ConfigError(f"--set expects section.key=value, got {text!r}")
    dotted, raw = text.split("=", 1)
    parts = dotted.strip().split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"--set expects section.key=value, got {text!r}")
    raw = raw.strip()
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return parts[0], parts[1], value


def load_config(path: str | Path | None = None, overrides: Sequence[str] = ()) -> Config:
    """The defaults, updated from the TOML file ``path`` (if given), then from ``overrides``.

    Raises ConfigError (unusable content) or OSError (unreadable file).
    """
    config = Config()
    if path is not None:
        config = Config.from_toml(Path(path).read_text(encoding="utf-8"), source=str(path))
    return config.with_overrides(overrides) if overrides else config


# --------------------------------------------------------------------------------------------
# TOML text


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, Mapping):
        return "{ " + ", ".join(f'"{k}" = {_toml_value(v)}' for k, v in value.items()) + " }"
    raise TypeError(f"no TOML form for {value!r}")


def format_toml(config: Config, *, comments: bool = False) -> str:
    """``config`` as TOML text (keys as configured, "auto" kept) that parses back to an equal Config;
    ``comments`` adds each section's description."""
    lines = []
    raw = config.as_raw_dict()
    for name, cls in _SECTIONS.items():
        if lines:
            lines.append("")
        if comments:
            doc = (cls.__doc__ or "").strip().splitlines()
            lines.extend(f"# {line.strip()}".rstrip().replace("``", "") for line in doc)
        lines.append(f"[{name}]")
        lines.extend(f"{key} = {_toml_value(value)}" for key, value in raw[name].items())
    return "\n".join(lines) + "\n"


def dump_defaults() -> str:
    """The default configuration as commented TOML text (parses back to ``Config()``)."""
    return "# hexpath configuration: every key with its default (hexpath config --dump).\n\n" + format_toml(
        Config(), comments=True
    )
