"""``build_fusion``: the node's fusion stage from its config and recording."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from thermokit.fusion import Fusion, FusionConfig, RuleSet
from thermokit.node._config import NodeConfig
from thermokit.node._resources import load_ground, site_anchor
from thermokit.node._steps import GroundMapping


def build_fusion(
    cfg: NodeConfig,
    recording_folder: str | Path | None,
    *,
    ground: Mapping[str, GroundMapping] | GroundMapping | None = None,
) -> Fusion:
    """Build the node's fusion stage (association, tracking, classes, rules) from its config.

    Parameters
    ----------
    cfg : NodeConfig
    recording_folder : the recording (the site anchor, the ground calibration); None for a
        live node
    ground : the ground calibration (camera id → mapping, or one for all); default: loaded
        as the config says; cameras without one get no estimated boxes

    Raises
    ------
    ConfigError
        Bad fusion or rules options; GPS positions without a site anchor.
    """
    folder = None if recording_folder is None else Path(recording_folder)
    anchor = site_anchor(cfg, folder)
    if anchor is None and any("lat_deg" in p for p in cfg.rules.get("positions", []) or []):
        from thermokit.node._config import ConfigError

        raise ConfigError(
            "rules.positions are given in WGS84 but there is no site anchor: set site.anchor "
            "{lat_deg, lon_deg, alt_m} or record metadata.site_anchor"
        )
    cameras = list(cfg.cameras)
    if ground is None:
        try:
            ground = load_ground(cfg, folder, cameras)
        except Exception:
            ground = {}
    if not isinstance(ground, Mapping):
        ground = {c: ground for c in cameras}
    return Fusion(
        cameras,
        FusionConfig.from_dict(cfg.fusion),
        RuleSet.from_dict(cfg.rules, anchor),
        anchor,
        {c: g for c, g in ground.items() if c in cameras},
    )
