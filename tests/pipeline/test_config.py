"""pipeline.config: defaults, strict validation naming the key, overrides, TOML round trips."""

from __future__ import annotations

import dataclasses
import math
import tomllib

import pytest

from pipeline.config import (
    MODEL_LIMITS,
    Config,
    ConfigError,
    GridConfig,
    PlannerConfig,
    VehicleConfig,
    dump_defaults,
    format_toml,
    load_config,
    parse_override,
)
from planner.derived_model import AUTO_RATIO_LIMIT


def test_defaults_are_design_section_6():
    c = Config()
    assert (c.vehicle.r_min, c.vehicle.footprint_radius) == (5.0, 1.0)
    assert (c.grid.r_c, c.grid.rotation_deg) == ("auto", 0.0)
    assert c.map.unknown == "occupied"
    assert (c.map.goal_topic, c.map.map_frame, c.map.base_frame) == ("/goal_pose", "map", "base_link")
    assert (c.map.height_min, c.map.height_max) == (0.2, 2.0)
    p = c.planner
    assert (p.model, p.w_n, p.w_kappa, p.cost_table, p.heuristic, p.timeout_s) == (
        "auto", 1.0, 5.0, "curvature_penalty", "obstacle_aware", 10.0,
    )
    assert (c.output.rerun, c.output.mcap, c.output.png) == (True, True, False)


def test_auto_values_resolve():
    c = Config()
    assert c.r_c == pytest.approx(5.0 / 3.329)
    assert c.sample_spacing == pytest.approx(c.r_c / 4)
    d = c.to_dict()
    assert d["grid"]["r_c"] == c.r_c and d["smoother"]["sample_spacing"] == c.sample_spacing
    # topics left to "auto" are found by type: the ingestion gets None
    assert c.map.topic("cloud") is None and c.map.topic("goal") == "/goal_pose"
    c2 = c.with_overrides(["vehicle.r_min=3", "smoother.sample_spacing=0.1"])
    assert c2.r_c == pytest.approx(3 / 3.329) and c2.sample_spacing == 0.1


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Config().vehicle.r_min = 3.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "override, key",
    [
        ("planner.w_kapa=3", "planner.w_kapa"),
        ("plannr.w_kappa=3", "plannr"),
        ("vehicle.r_min=0", "vehicle.r_min"),
        ("vehicle.r_min=-2", "vehicle.r_min"),
        ("vehicle.r_min=nan", "vehicle.r_min"),
        ("vehicle.r_min=inf", "vehicle.r_min"),
        ('vehicle.r_min="5"', "vehicle.r_min"),
        ("vehicle.r_min=true", "vehicle.r_min"),
        ("vehicle.footprint_radius=-0.1", "vehicle.footprint_radius"),
        ("grid.r_c=0.3", "grid.r_c"),  # r_min / r_c = 16.7 > 13, the auto model's limit
        ("grid.r_c=0", "grid.r_c"),
        ("grid.r_c=big", "grid.r_c"),
        ("grid.rotation_deg=nan", "grid.rotation_deg"),
        ("map.unknown=maybe", "map.unknown"),
        ("map.ground=hills", "map.ground"),
        ('map.cloud_topic=""', "map.cloud_topic"),
        ("map.voxel_m=-1", "map.voxel_m"),
        ("map.voxel_m=0", "map.voxel_m"),
        ("map.height_max=0.1", "map.height_max"),
        ("map.outlier_removal=1", "map.outlier_removal"),
        ("planner.model=c4", "planner.model"),
        ("planner.w_n=0", "planner.w_n"),
        ("planner.w_kappa=-1", "planner.w_kappa"),
        ("planner.cost_table=ribbn", "planner.cost_table"),
        ("planner.cost_table=[0, 1, 2]", "planner.cost_table"),
        ("planner.cost_table=[0, 1, 2, 3, 4, 5, 6, 7, -8]", "planner.cost_table.9"),
        ('planner.cost_table={"1" = 0}', "planner.cost_table"),
        ("planner.heuristic=manhattan", "planner.heuristic"),
        ("planner.timeout_s=0", "planner.timeout_s"),
        ("planner.timeout_s=-1", "planner.timeout_s"),
        ("smoother.sample_spacing=0", "smoother.sample_spacing"),
        ("replay.every_n_clouds=0", "replay.every_n_clouds"),
        ("replay.every_n_clouds=1.5", "replay.every_n_clouds"),
        ("output.png=yes", "output.png"),
    ],
)
def test_every_validation_error_names_its_key(override, key):
    with pytest.raises(ConfigError) as info:
        Config().with_overrides([override])
    assert info.value.key == key
    assert key in str(info.value)


def test_unknown_key_suggests_the_close_one():
    with pytest.raises(ConfigError, match=r"^unknown key planner.w_kapa \(did you mean w_kappa\?\)$"):
        Config().with_overrides(["planner.w_kapa=3"])
    with pytest.raises(ConfigError, match=r"unknown section \[vehicel\] \(did you mean vehicle\?\)"):
        Config.from_toml("[vehicel]\nr_min = 3\n")


def test_ratio_limit_is_the_c3_bound_and_names_grid_r_c():
    r_min = 5.0
    Config().with_overrides(["planner.model=c3", f"grid.r_c={r_min / 3.329!r}"])  # exactly at the limit: fine
    with pytest.raises(ConfigError, match="grid.r_c") as info:
        Config().with_overrides(["planner.model=c3", f"grid.r_c={r_min / 3.329 * 0.999!r}"])
    assert "3.329" in str(info.value)
    # the unconstrained baseline ignores curvature, so any r_c goes
    assert Config().with_overrides(["planner.model=unconstrained", "grid.r_c=0.5"]).r_c == 0.5


def test_auto_model_allows_finer_cells_up_to_the_derived_limit():
    # r_min 5 m: the derived windows serve r_min / r_c up to 15 (finer cells, issue 10), the
    # largest shipped table
    assert MODEL_LIMITS["auto"] == AUTO_RATIO_LIMIT == 13.0
    assert Config().with_overrides(["planner.model=auto", "grid.r_c=0.5"]).r_c == 0.5
    assert Config().with_overrides(["grid.r_c=0.5"]).planner.model == "auto"  # the default: r_c may be set freely
    assert Config().with_overrides(["planner.model=auto", f"grid.r_c={5 / 13!r}"]).r_c == 5 / 13
    with pytest.raises(ConfigError, match="grid.r_c") as info:
        Config().with_overrides(["planner.model=auto", "grid.r_c=0.3"])
    assert "auto model's limit 13" in str(info.value)


def test_python_construction_is_validated_too():
    with pytest.raises(ConfigError, match="vehicle.r_min"):
        VehicleConfig(r_min=float("nan"))
    with pytest.raises(ConfigError, match="grid.r_c"):
        Config(grid=GridConfig(r_c=0.3))
    with pytest.raises(ConfigError, match=r"\[planner\] must be a PlannerConfig"):
        Config(planner={"w_n": 1.0})  # type: ignore[arg-type]


def test_auto_r_c_follows_r_min():
    assert Config(vehicle=VehicleConfig(r_min=50.0)).r_c == pytest.approx(50 / 3.329)
    with pytest.raises(ConfigError, match="planner.heuristic"):
        PlannerConfig(heuristic="dijkstra")


def test_overrides_parse_toml_values_and_fall_back_to_strings():
    assert parse_override("planner.w_kappa=3") == ("planner", "w_kappa", 3)
    assert parse_override("output.png=true") == ("output", "png", True)
    assert parse_override('map.unknown="free"') == ("map", "unknown", "free")
    assert parse_override("map.cloud_topic=/velodyne_points") == ("map", "cloud_topic", "/velodyne_points")
    assert parse_override("planner.cost_table=[0,0,0,0,0,0,0,0,1]")[2] == [0, 0, 0, 0, 0, 0, 0, 0, 1]
    c = Config().with_overrides(["planner.w_kappa=3", "planner.w_kappa=4.5", "map.unknown=free"])
    assert c.planner.w_kappa == 4.5 and isinstance(c.planner.w_kappa, float)
    assert c.map.unknown == "free"
    for bad in ("planner.w_kappa", "w_kappa=3", "planner.w.kappa=3", ".x=1"):
        with pytest.raises(ConfigError, match="section.key=value"):
            parse_override(bad)


def test_inline_cost_table_as_list_or_table():
    costs = [0.0, 0.1, 0.2, 0.2, 1.0, 0.0, 1.0, 0.1, 1.0]
    a = Config().with_overrides([f"planner.cost_table={costs}"])
    text = "[planner]\ncost_table = { " + ", ".join(f'"{i + 1}" = {c}' for i, c in enumerate(costs)) + " }\n"
    b = Config.from_toml(text)
    assert a == b
    assert a.planner.cost_table == tuple(costs)
    assert a.planner.cost_table_arg == {i + 1: c for i, c in enumerate(costs)}
    assert Config().planner.cost_table_arg == "curvature_penalty"
    assert a.to_dict()["planner"]["cost_table"] == {str(i + 1): c for i, c in enumerate(costs)}


def test_dump_defaults_parses_back_to_the_defaults():
    text = dump_defaults()
    assert Config.from_toml(text) == Config()
    data = tomllib.loads(text)
    assert set(data) == {"vehicle", "grid", "map", "planner", "smoother", "replay", "output"}
    assert data["grid"]["r_c"] == "auto"


@pytest.mark.parametrize(
    "overrides",
    [
        [],
        ["grid.r_c=2", "grid.rotation_deg=15", "map.unknown=free", "output.png=true"],
        ["planner.cost_table=[0, 1, 2, 3, 4, 5, 6, 7, 8]", 'map.goal_topic="/move_base_simple/goal"'],
    ],
)
def test_format_toml_round_trips(overrides):
    c = Config().with_overrides(overrides)
    assert Config.from_toml(format_toml(c)) == c
    # the resolved dict loads too, to the same effective values
    resolved = Config.from_dict(c.to_dict())
    assert resolved.r_c == c.r_c and resolved.sample_spacing == c.sample_spacing


def test_load_config_from_file(tmp_path):
    f = tmp_path / "car.toml"
    f.write_text("[vehicle]\nr_min = 8\nfootprint_radius = 1.2\n\n[planner]\nheuristic = \"euclidean\"\n")
    c = load_config(f, ["planner.w_kappa=2"])
    assert (c.vehicle.r_min, c.vehicle.footprint_radius, c.planner.heuristic, c.planner.w_kappa) == (
        8.0, 1.2, "euclidean", 2.0,
    )
    assert load_config() == Config()


def test_load_config_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[vehicle\nr_min = 3\n")
    with pytest.raises(ConfigError, match="bad.toml: not valid TOML"):
        load_config(bad)
    with pytest.raises(OSError):
        load_config(tmp_path / "missing.toml")
    scalar = tmp_path / "scalar.toml"
    scalar.write_text("vehicle = 3\n")
    with pytest.raises(ConfigError, match=r"\[vehicle\] must be a table"):
        load_config(scalar)


def test_resolved_values_are_finite_numbers():
    d = Config().to_dict()
    for section in d.values():
        for value in section.values():
            if isinstance(value, float):
                assert math.isfinite(value)
