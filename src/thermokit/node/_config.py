"""The node's YAML configuration: :class:`NodeConfig` (what ``examples/node-parking.yaml`` holds).

Layout (every key optional unless said; unknown keys are errors, so a typo never goes
unnoticed)::

    node: {id: parking-01}
    site:                       # the site anchor (the site frame is ENU at it)
      anchor: recording         # "recording" (metadata.site_anchor) or {lat_deg, lon_deg, alt_m}
    ground:                     # the ground calibration (pixels -> site metres)
      survey: survey            # calibrate from <recording>/<survey> (default), or
      file: ground.yaml         # a saved GroundCalibration (relative: to the recording)
      skip_bad_planes: true     # a plane the survey cannot calibrate is left out (default)
    cameras:                    # one entry per camera chain; the order is kept
      thermal:
        calibration: calibration/thermal.yaml   # default: <recording>/calibration/<cam>.yaml
        scale: 1.0              # process at this fraction of the camera's resolution
        max_width_px: null      # … and at most this wide (e.g. 768 for a 6 MP camera)
        chain:                  # steps in order: a name, or {name: {options}}
          - undistort
          - stabilize: {mode: homography}
          - foreground: {method: gaussian, k_sigma: 4.0}
          - blobs: {min_area_px: 12}
          - refpoint
          - ground: {sigma_px: 0.7}
          - wgs84
    fusion: {gate_m: 2.5, ...}  # see thermokit.fusion.FusionConfig
    rules:
      zones: [{name: lot, polygon: [[x, y], ...]}]     # site metres
      positions: [{name: gate, lat_deg: .., lon_deg: .., radius_m: 3}]
      enter_frames: 3
      leave_frames: 3
      dwell_s: null
      count_threshold: null
      startup_s: 0.5            # objects first seen before this are "present at t = 0"
    output: {thumbnails: false, thumbnail_px: 32}
    sources: / runtime: / central:   # the node runtime's (thermokit node run), see
                                     # docs/node-runtime.md
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from thermokit._errors import InvalidInputError, ThermokitIOError

TOP_KEYS = ("node", "site", "ground", "cameras", "fusion", "rules", "output")
#: Sections of the same file that the node runtime reads (``thermokit node run``,
#: ``thermokit.node._runtime_config``, docs/node-runtime.md); accepted and ignored here.
RUNTIME_KEYS = ("sources", "runtime", "central")
CAMERA_KEYS = ("calibration", "scale", "max_width_px", "chain", "kind")
RULE_KEYS = (
    "zones",
    "positions",
    "enter_frames",
    "leave_frames",
    "dwell_s",
    "count_threshold",
    "startup_s",
    "min_age_s",
    "appear_classes",
    "classes",
    "host_classes",
    "host_gate_m",
)
OUTPUT_KEYS = ("thumbnails", "thumbnail_px")
GROUND_KEYS = ("survey", "file", "skip_bad_planes")
SITE_KEYS = ("anchor",)
NODE_KEYS = ("id",)


class ConfigError(InvalidInputError):
    """A node configuration that cannot be used; the message names the key and the fix."""


def _unknown(section: str, given: Mapping[str, Any], allowed: tuple[str, ...]) -> None:
    bad = [k for k in given if k not in allowed]
    if bad:
        raise ConfigError(
            f"unknown key(s) {', '.join(map(repr, bad))} in {section}: allowed are "
            f"{', '.join(allowed)}"
        )


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise ConfigError(f"{where} must be a mapping, got {type(value).__name__}: {value!r}")
    return {str(k): v for k, v in value.items()}


def parse_steps(value: Any, where: str) -> list[tuple[str, dict[str, Any]]]:
    """``[name, {name: {options}}, …]`` → ``[(name, options), …]``."""
    if not isinstance(value, list) or not value:
        raise ConfigError(f"{where} must be a non-empty list of steps, got {value!r}")
    out: list[tuple[str, dict[str, Any]]] = []
    for i, item in enumerate(value):
        if isinstance(item, str):
            out.append((item, {}))
        elif isinstance(item, Mapping) and len(item) == 1:
            ((name, opts),) = item.items()
            out.append((str(name), _mapping(opts, f"{where}[{i}].{name}")))
        else:
            raise ConfigError(
                f"{where}[{i}] must be a step name or {{name: {{options}}}}, got {item!r}"
            )
    return out


@dataclass
class NodeConfig:
    """A sensor node's configuration (see the module docstring for the YAML layout).

    Attributes
    ----------
    node_id : str
    anchor : ``"recording"`` or a dict ``{lat_deg, lon_deg, alt_m}``
    ground : ``{"survey": folder}`` or ``{"file": path}``
    skip_bad_planes : calibrating from the survey, a plane that cannot be calibrated (too
        few targets found or matched) is left out — its pixels map to no position, counted
        as ``unlocated`` — instead of stopping the node (``ground.skip_bad_planes``, default
        true)
    cameras : camera id → ``{"calibration": path or None, "scale": float, "chain": [(step,
        options), …], "kind": str or None}``
    fusion : options of :class:`thermokit.fusion.FusionConfig`
    rules : the rules section (zones, positions, enter/leave frames, dwell, count, startup)
    output : ``{"thumbnails": bool, "thumbnail_px": int}``
    path : the file it was read from (None when built in code); relative paths in it are
        relative to the recording, not to the file
    """

    node_id: str = "node"
    anchor: str | dict[str, float] = "recording"
    ground: dict[str, str] = field(default_factory=lambda: {"survey": "survey"})
    cameras: dict[str, dict[str, Any]] = field(default_factory=dict)
    fusion: dict[str, Any] = field(default_factory=dict)
    rules: dict[str, Any] = field(default_factory=dict)
    output: dict[str, Any] = field(default_factory=lambda: {"thumbnails": False})
    path: Path | None = None
    skip_bad_planes: bool = True

    @classmethod
    def load(cls, path: str | Path) -> NodeConfig:
        """Read and check a node YAML file.

        Raises
        ------
        ThermokitIOError
            The file is missing or is not YAML.
        ConfigError
            Unknown keys, wrong types, unknown step names, bad zones.
        """
        p = Path(path)
        if not p.is_file():
            raise ThermokitIOError(
                f"node config {p} not found: pass --config with a node YAML "
                "(examples/node-parking.yaml is one)"
            )
        try:
            doc = yaml.safe_load(p.read_text())
        except yaml.YAMLError as exc:
            raise ThermokitIOError(f"node config {p} is not valid YAML: {exc}") from exc
        cfg = cls.from_dict(_mapping(doc, f"node config {p}"))
        cfg.path = p
        return cfg

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> NodeConfig:
        """Build from the parsed YAML (see :meth:`load`)."""
        doc = copy.deepcopy(dict(doc))
        _unknown("the node config", doc, TOP_KEYS + RUNTIME_KEYS)
        node = _mapping(doc.get("node"), "node")
        _unknown("node", node, NODE_KEYS)
        site = _mapping(doc.get("site"), "site")
        _unknown("site", site, SITE_KEYS)
        anchor = site.get("anchor", "recording")
        if isinstance(anchor, Mapping):
            anchor = _mapping(anchor, "site.anchor")
            _unknown("site.anchor", anchor, ("lat_deg", "lon_deg", "alt_m"))
            try:
                anchor = {
                    "lat_deg": float(anchor["lat_deg"]),
                    "lon_deg": float(anchor["lon_deg"]),
                    "alt_m": float(anchor.get("alt_m", 0.0)),
                }
            except (KeyError, TypeError, ValueError) as exc:
                raise ConfigError(
                    f"site.anchor needs numbers lat_deg, lon_deg (and alt_m): {exc}"
                ) from exc
        elif anchor != "recording":
            raise ConfigError(
                f"site.anchor must be 'recording' or {{lat_deg, lon_deg, alt_m}}, got {anchor!r}"
            )
        ground = _mapping(doc.get("ground", {"survey": "survey"}), "ground")
        _unknown("ground", ground, GROUND_KEYS)
        skip = ground.pop("skip_bad_planes", True)
        if not isinstance(skip, bool):
            raise ConfigError(f"ground.skip_bad_planes must be true or false, got {skip!r}")
        if len(ground) != 1:
            raise ConfigError(
                "ground must name exactly one source: {survey: <folder in the recording>} or "
                f"{{file: <ground calibration YAML>}}, got {ground!r}"
            )
        ground = {k: str(v) for k, v in ground.items()}
        self_skip = skip
        cams_doc = _mapping(doc.get("cameras"), "cameras")
        if not cams_doc:
            raise ConfigError("cameras is empty: configure at least one camera chain")
        cameras: dict[str, dict[str, Any]] = {}
        for cam, entry in cams_doc.items():
            e = _mapping(entry, f"cameras.{cam}")
            _unknown(f"cameras.{cam}", e, CAMERA_KEYS)
            try:
                scale = float(e.get("scale", 1.0))
            except (TypeError, ValueError):
                scale = float("nan")
            if not 0.0 < scale <= 1.0:
                raise ConfigError(f"cameras.{cam}.scale must be in (0, 1], got {e.get('scale')!r}")
            mw = e.get("max_width_px")
            if mw is not None and (isinstance(mw, bool) or not isinstance(mw, int) or mw < 16):
                raise ConfigError(f"cameras.{cam}.max_width_px must be an int >= 16, got {mw!r}")
            steps = parse_steps(e.get("chain"), f"cameras.{cam}.chain")
            from thermokit.node._steps import STEPS  # the registry (lazy: _steps imports cv2)

            for name, _ in steps:
                if name not in STEPS:
                    raise ConfigError(
                        f"cameras.{cam}.chain: unknown step {name!r}; known steps: "
                        f"{', '.join(sorted(STEPS))}"
                    )
            cameras[cam] = {
                "calibration": None if e.get("calibration") is None else str(e["calibration"]),
                "scale": scale,
                "max_width_px": mw,
                "chain": steps,
                "kind": None if e.get("kind") is None else str(e["kind"]),
            }
        rules = _mapping(doc.get("rules"), "rules")
        _unknown("rules", rules, RULE_KEYS)
        for key in ("zones", "positions"):
            items = rules.get(key, [])
            if not isinstance(items, list):
                raise ConfigError(f"rules.{key} must be a list, got {items!r}")
        output = _mapping(doc.get("output"), "output")
        _unknown("output", output, OUTPUT_KEYS)
        if not isinstance(output.get("thumbnails", False), bool):
            raise ConfigError(f"output.thumbnails must be true or false, got {output!r}")
        px = output.get("thumbnail_px", 32)
        if isinstance(px, bool) or not isinstance(px, int) or not 4 <= px <= 128:
            raise ConfigError(f"output.thumbnail_px must be an int in [4, 128], got {px!r}")
        output = {"thumbnails": bool(output.get("thumbnails", False)), "thumbnail_px": px}
        fusion = _mapping(doc.get("fusion"), "fusion")
        from thermokit.fusion import FusionConfig, RuleSet

        FusionConfig.from_dict(fusion)  # check now: errors at load, not mid-run
        RuleSet.from_dict(rules, anchor=None)  # zones / positions (GPS ones need the anchor)
        cfg = cls(
            node_id=str(node.get("id", "node")),
            anchor=anchor,
            ground=ground,
            cameras=cameras,
            fusion=fusion,
            rules=rules,
            output=output,
            skip_bad_planes=self_skip,
        )
        return cfg
