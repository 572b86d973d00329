"""Scenarios: every constant of the simulated cell, read from YAML with units and ranges.

The shipped ``config/scenario_default.yaml`` holds every value (documented
with its unit); a user scenario names only what it changes and is merged over
it. Each section becomes a frozen dataclass; a missing, unknown or
out-of-range key is a ScenarioError naming it.
"""

from __future__ import annotations

import copy
import dataclasses
import pathlib
from typing import Any, TypeVar

import yaml

from cell_sim.geometry import top_diameter_mm

SCENARIO_FILE = 'scenario_default.yaml'


def default_scenario_path() -> pathlib.Path:
    """The shipped default scenario: in the installed package's share directory, else beside the source."""
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415
        installed = pathlib.Path(get_package_share_directory('cell_sim')) / 'config' / SCENARIO_FILE
        if installed.is_file():
            return installed
    except (ImportError, LookupError, ValueError):
        pass
    return pathlib.Path(__file__).resolve().parent.parent / 'config' / SCENARIO_FILE


class ScenarioError(ValueError):
    """A scenario file is unreadable or a value is missing, unknown or out of range."""


def _range(low: float, high: float) -> dict[str, tuple[float, float]]:
    return {'range': (low, high)}


@dataclasses.dataclass(frozen=True)
class Layout:
    panels: int = dataclasses.field(metadata=_range(1, 100))
    rows: int = dataclasses.field(metadata=_range(1, 50))
    columns: int = dataclasses.field(metadata=_range(1, 50))
    pitch_x_mm: float = dataclasses.field(metadata=_range(5.0, 500.0))
    pitch_y_mm: float = dataclasses.field(metadata=_range(5.0, 500.0))
    thickness_mm: float = dataclasses.field(metadata=_range(1.0, 50.0))
    fixture_x_mm: float = dataclasses.field(metadata=_range(-5000.0, 5000.0))
    fixture_y_mm: float = dataclasses.field(metadata=_range(-5000.0, 5000.0))
    fixture_z_mm: float = dataclasses.field(metadata=_range(-5000.0, 5000.0))

    @property
    def holes_per_panel(self) -> int:
        return self.rows * self.columns


@dataclasses.dataclass(frozen=True)
class Tool:
    pilot_diameter_mm: float = dataclasses.field(metadata=_range(1.0, 20.0))
    included_angle_deg: float = dataclasses.field(metadata=_range(60.0, 140.0))
    flutes: int = dataclasses.field(metadata=_range(1, 8))


@dataclasses.dataclass(frozen=True)
class Process:
    spindle_speed_rpm: float = dataclasses.field(metadata=_range(100.0, 30000.0))
    feed_rate_mm_per_min: float = dataclasses.field(metadata=_range(10.0, 3000.0))
    clamp_force_newton: float = dataclasses.field(metadata=_range(10.0, 5000.0))
    home_position_mm: float = dataclasses.field(metadata=_range(-50.0, -0.5))
    approach_gap_mm: float = dataclasses.field(metadata=_range(0.05, 10.0))
    rapid_speed_mm_per_s: float = dataclasses.field(metadata=_range(1.0, 500.0))
    dwell_s: float = dataclasses.field(metadata=_range(0.0, 5.0))
    foot_travel_mm: float = dataclasses.field(metadata=_range(0.1, 20.0))
    clamp_time_s: float = dataclasses.field(metadata=_range(0.05, 10.0))
    thrust_n_per_mm2: float = dataclasses.field(metadata=_range(0.0, 50.0))

    @property
    def feed_mm_per_s(self) -> float:
        return self.feed_rate_mm_per_min / 60.0


@dataclasses.dataclass(frozen=True)
class Errors:
    calibration_offset_mm: float = dataclasses.field(metadata=_range(-1.0, 1.0))
    pose_deflection_mm: float = dataclasses.field(metadata=_range(0.0, 1.0))
    compliance_variation: float = dataclasses.field(metadata=_range(0.0, 0.9))
    panel_offset_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    load_compliance_mm_per_n: float = dataclasses.field(metadata=_range(0.0, 0.01))
    random_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    reclamp_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    tool_wear_mm_per_cut: float = dataclasses.field(metadata=_range(0.0, 0.01))
    springback_mean_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    springback_hole_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    springback_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    pilot_edge_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    cone_contact_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))
    # The local laminate's stiffness (fibre and resin content) relative to nominal: it sets the
    # energy and AE of the cut and how far the cone springs back (0: uniform material).
    stiffness_std: float = dataclasses.field(default=0.0, metadata=_range(0.0, 0.5))
    springback_per_stiffness_mm: float = dataclasses.field(default=0.0, metadata=_range(0.0, 5.0))
    # The panel's material batch (cure, fibre volume fraction): a stiffness offset of its own for
    # every panel, drawn once per campaign, beside any ``panel_conditions`` offset (0: none).
    panel_stiffness_std: float = dataclasses.field(default=0.0, metadata=_range(0.0, 0.5))
    # A laminate far from nominal (resin-starved or resin-rich) cuts less predictably: the random
    # error's std grows by this much per unit of |relative stiffness| (0: the same at every hole).
    random_spread_per_stiffness: float = dataclasses.field(default=0.0, metadata=_range(0.0, 100.0))
    # Local defects (porosity, a resin pocket, an inner delamination) at a fraction of the holes: the
    # unsupported plies give under the cone, so each cut's depth scatters by ``defect_depth_std_mm``
    # x the defect's severity (0..1, uniform), and the voids take less energy and the unsupported
    # fibres break louder: energy x (1 - ``defect_energy`` x severity), AE x (1 + ``defect_ae`` x severity).
    defect_fraction: float = dataclasses.field(default=0.0, metadata=_range(0.0, 1.0))
    defect_depth_std_mm: float = dataclasses.field(default=0.0, metadata=_range(0.0, 0.5))
    defect_energy: float = dataclasses.field(default=0.0, metadata=_range(0.0, 0.9))
    defect_ae: float = dataclasses.field(default=0.0, metadata=_range(0.0, 5.0))


@dataclasses.dataclass(frozen=True)
class Dynamics:
    mode_frequency_hz: float = dataclasses.field(metadata=_range(1.0, 500.0))
    mode_damping_ratio: float = dataclasses.field(metadata=_range(0.001, 0.5))
    effector_mode_hz: float = dataclasses.field(metadata=_range(100.0, 12000.0))
    effector_damping_ratio: float = dataclasses.field(metadata=_range(0.001, 0.5))


@dataclasses.dataclass(frozen=True)
class Signals:
    idle_power_w: float = dataclasses.field(metadata=_range(0.0, 5000.0))
    specific_energy_j_per_mm3: float = dataclasses.field(metadata=_range(0.01, 20.0))
    power_lag_s: float = dataclasses.field(metadata=_range(0.0, 1.0))
    power_noise_w: float = dataclasses.field(metadata=_range(0.0, 100.0))
    energy_variation: float = dataclasses.field(metadata=_range(0.0, 0.5))
    ae_baseline_v: float = dataclasses.field(metadata=_range(0.0, 10.0))
    ae_gain_v: float = dataclasses.field(metadata=_range(0.0, 10.0))
    ae_exponent: float = dataclasses.field(metadata=_range(0.1, 2.0))
    ae_burst_rate_per_s: float = dataclasses.field(metadata=_range(0.0, 10000.0))
    ae_burst_amplitude_v: float = dataclasses.field(metadata=_range(0.0, 10.0))
    ae_burst_decay_s: float = dataclasses.field(metadata=_range(0.0001, 1.0))
    ae_noise_v: float = dataclasses.field(metadata=_range(0.0, 1.0))
    accel_line_gain: float = dataclasses.field(metadata=_range(0.0, 10.0))
    accel_baseline_m_s2: float = dataclasses.field(metadata=_range(0.0, 100.0))
    accel_harmonics: int = dataclasses.field(metadata=_range(1, 10))
    accel_mode_gain: float = dataclasses.field(metadata=_range(0.0, 10.0))
    accel_noise_m_s2: float = dataclasses.field(metadata=_range(0.0, 100.0))
    accel_range_m_s2: float = dataclasses.field(metadata=_range(1.0, 100000.0))
    encoder_noise_mm: float = dataclasses.field(metadata=_range(0.0, 1.0))
    bad_signal_fraction: float = dataclasses.field(metadata=_range(0.0, 1.0))


@dataclasses.dataclass(frozen=True)
class PanelCondition:
    panel: int = dataclasses.field(metadata=_range(1, 100))
    energy_factor: float = dataclasses.field(default=1.0, metadata=_range(0.1, 10.0))
    ae_factor: float = dataclasses.field(default=1.0, metadata=_range(0.1, 10.0))
    depth_offset_mm: float = dataclasses.field(default=0.0, metadata=_range(-1.0, 1.0))
    stiffness_offset: float = dataclasses.field(default=0.0, metadata=_range(-0.5, 0.5))
    tool_wear_mm_per_cut: float | None = dataclasses.field(default=None, metadata=_range(0.0, 0.01))


@dataclasses.dataclass(frozen=True)
class CameraModel:
    width_px: int = dataclasses.field(metadata=_range(64, 8192))
    height_px: int = dataclasses.field(metadata=_range(64, 8192))
    mm_per_pixel: float = dataclasses.field(metadata=_range(0.001, 0.1))
    centring_std_mm: float = dataclasses.field(metadata=_range(0.0, 5.0))
    blur_sigma_px: float = dataclasses.field(metadata=_range(0.0, 50.0))
    bore_blur_sigma_px: float = dataclasses.field(metadata=_range(0.0, 50.0))
    noise_std: float = dataclasses.field(metadata=_range(0.0, 100.0))
    light_level: float = dataclasses.field(metadata=_range(0.0, 5.0))
    light_gradient: float = dataclasses.field(metadata=_range(0.0, 1.0))
    breakout_severity: float = dataclasses.field(metadata=_range(0.0, 1.0))
    rim_definition_std_mm: float = dataclasses.field(metadata=_range(0.0, 0.5))


@dataclasses.dataclass(frozen=True)
class Scenario:
    seed: int = dataclasses.field(metadata=_range(0, 2**32 - 1))
    layout: Layout
    tool: Tool
    process: Process
    errors: Errors
    dynamics: Dynamics
    signals: Signals
    panel_conditions: tuple[PanelCondition, ...]
    camera: CameraModel

    def condition(self, panel: int) -> PanelCondition:
        """The conditions of a panel (neutral unless the scenario names it)."""
        for condition in self.panel_conditions:
            if condition.panel == panel:
                return condition
        return PanelCondition(panel=panel)


T = TypeVar('T')


def _build(cls: type[T], content: Any, where: str) -> T:
    if not isinstance(content, dict):
        raise ScenarioError(f'{where}: expected a mapping, got {content!r}')
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(content) - set(fields))
    if unknown:
        raise ScenarioError(f'{where}: unknown key(s) {unknown}')
    values: dict[str, Any] = {}
    for name, field in fields.items():
        here = f'{where}.{name}' if where else name
        if name not in content:
            if field.default is dataclasses.MISSING:
                raise ScenarioError(f'{here}: missing')
            continue
        values[name] = _value(field, content[name], here)
    return cls(**values)


def _value(field: dataclasses.Field[Any], value: Any, where: str) -> Any:
    kind = field.type if isinstance(field.type, str) else getattr(field.type, '__name__', '')
    if kind.startswith('tuple[PanelCondition'):
        if not isinstance(value, list):
            raise ScenarioError(f'{where}: expected a list of panel conditions')
        conditions = tuple(_build(PanelCondition, item, f'{where}[{i}]') for i, item in enumerate(value))
        if len({c.panel for c in conditions}) != len(conditions):
            raise ScenarioError(f'{where}: a panel is named twice')
        return conditions
    section = {'Layout': Layout, 'Tool': Tool, 'Process': Process, 'Errors': Errors,
               'Dynamics': Dynamics, 'Signals': Signals, 'CameraModel': CameraModel}.get(kind)
    if section is not None:
        return _build(section, value, where)
    if value is None and 'None' in kind:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ScenarioError(f'{where}: expected a number, got {value!r}')
    if kind.startswith('int') and not isinstance(value, int):
        raise ScenarioError(f'{where}: expected an integer, got {value!r}')
    low, high = field.metadata['range']
    if not low <= value <= high:
        raise ScenarioError(f'{where}: {value!r} is outside [{low}, {high}]')
    return int(value) if kind.startswith('int') else float(value)


def _merge(base: dict[str, Any], override: dict[str, Any], where: str = '') -> dict[str, Any]:
    merged = copy.deepcopy(base)
    for key, value in override.items():
        here = f'{where}.{key}' if where else str(key)
        if key not in merged:
            raise ScenarioError(f'{here}: unknown key')
        if isinstance(merged[key], dict) and isinstance(value, dict):
            merged[key] = _merge(merged[key], value, here)
        else:
            merged[key] = value
    return merged


class _UniqueKeyLoader(yaml.SafeLoader):
    """safe_load's loader, refusing a key given twice in one mapping (YAML says keys are unique;
    PyYAML keeps the last one silently, so a scenario's earlier value would be lost unseen)."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(None, None, f'key {key!r} given twice', key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _read(path: pathlib.Path) -> dict[str, Any]:
    try:
        content = yaml.load(path.read_text(encoding='utf-8'), Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except OSError as error:
        raise ScenarioError(f'scenario {str(path)!r} cannot be read: {error.strerror}') from error
    except UnicodeDecodeError as error:
        raise ScenarioError(f'scenario {str(path)!r} is not UTF-8 text (byte {error.start}): not a YAML file'
                            ) from error
    except yaml.YAMLError as error:
        raise ScenarioError(f'scenario {str(path)!r} is not valid YAML: {error}') from error
    if content is None:
        return {}
    if not isinstance(content, dict):
        raise ScenarioError(f'scenario {str(path)!r} is not a mapping')
    return content


# The deepest target the spindle drive accepts by default (its max_target_depth_mm), mm.
DEEPEST_TARGET_MM = 4.0


def check_camera_field(scenario: Scenario) -> None:
    """ScenarioError unless the camera sees the whole of the deepest countersink the drive cuts,
    off-centre by 3 sigma: a cone wider than the image leaves no rim to measure (the inspector
    refuses every such image). For a campaign (cell run), not for every reader of a scenario
    (a bag's layout, say)."""
    camera, tool = scenario.camera, scenario.tool
    field_mm = min(camera.width_px, camera.height_px) * camera.mm_per_pixel
    top_mm = top_diameter_mm(DEEPEST_TARGET_MM, pilot_diameter_mm=tool.pilot_diameter_mm,
                             included_angle_deg=tool.included_angle_deg)
    needed_mm = top_mm + 6.0 * camera.centring_std_mm
    if field_mm < needed_mm:
        raise ScenarioError(f'camera: a field of {field_mm:g} mm ({min(camera.width_px, camera.height_px)} px x '
                            f'{camera.mm_per_pixel:g} mm) cannot hold the deepest countersink the drive cuts '
                            f'({DEEPEST_TARGET_MM:g} mm deep, {top_mm:.2f} mm across, off the axis by up to 3 x '
                            f'{camera.centring_std_mm:g} mm): {needed_mm:.2f} mm needed')


def load_scenario(path: str | pathlib.Path | None = None, *, overrides: dict[str, Any] | None = None) -> Scenario:
    """The default scenario, with a user scenario file and then ``overrides`` merged over it."""
    default = default_scenario_path()
    content = _read(default)
    user = _read(pathlib.Path(path)) if path else {}  # its errors name the file already
    try:
        content = _merge(content, user)
        if overrides:
            content = _merge(content, overrides)
        return _build(Scenario, content, '')
    except ScenarioError as error:
        source = path or default
        raise ScenarioError(f'scenario {str(source)!r}: {error}') from error
