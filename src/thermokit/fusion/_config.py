"""Options of the fusion stage (the ``fusion`` section of the node config)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from thermokit._errors import InvalidInputError


@dataclass(frozen=True)
class FusionConfig:
    """How the observations of all cameras become tracked, classified objects.

    Association (per frame set, camera by camera):

    gate_m : an observation joins an object only within this distance, metres
    gate_probability : … and within this chi-square gate (2 dof) of the combined σ
    model_sigma_m : disagreement of two cameras' reference points beyond their σ, metres
        (different silhouettes of the same object); added in quadrature

    Tracking (:class:`thermokit.track.GroundTracker`):

    accel_std_mps2, confirm_hits, max_misses : its options (``max_misses`` frame sets of
        coasting before a track ends: the coast time)
    min_sigma_m : floor of a detection's σ given to the tracker, metres
    park_speed_mps, park_s : a car slower than this whose detections stop (it was absorbed
        into the background) is kept, parked at its last position, for ``park_s`` seconds;
        a new track starting within ``park_gate_m`` of it takes its id back
    reacquire_s, reacquire_gate_m : a track that ends (not a parked car) stays, at its last
        position, for ``reacquire_s``; a new track starting within ``reacquire_gate_m`` of
        where it would be now takes its id back (0 s: off). Its ``leave``, if it is not
        re-acquired, is still dated when it was last seen.
    fragment_max_travel_m : a track within ``park_gate_m`` of a car that has moved less than
        this is a part of that car (class car: the warm bonnet a thermal camera sees); one
        that ends there so (or being a car itself) was a fragment or a duplicate of that car:
        its end is no ``leave``

    Classification (per track, from the running medians of its attributes; see
    :func:`thermokit.fusion.classify`):

    car_min_area_m2 : ground-projected blob area from which an object is a car
    car_min_speed_mps : faster objects are cars (people walk < 2.5 m/s)
    person_min_area_m2 : smaller blobs are ``debris`` / ``unknown``
    warm_c : a thermal mean temperature at least this makes a small object a person
    car_length_m, car_width_m, car_ref_offset_m : a car's footprint centre lies beyond the
        box's bottom-centre by ``L/2·|cos θ| + W/2·|sin θ| − car_ref_offset_m`` along the
        viewing direction (θ: heading vs view); ``car_footprint`` false switches it off
    person_ref_offset_m : the footprint centre of any other object lies this far beyond the
        bottom-centre along the viewing direction (half a standing person's depth)
    """

    gate_m: float = 3.0
    gate_probability: float = 0.999
    model_sigma_m: float = 0.35
    accel_std_mps2: float = 2.0
    confirm_hits: int = 3
    max_misses: int = 10
    min_sigma_m: float = 0.05
    park_speed_mps: float = 0.5
    park_s: float = 3600.0
    park_gate_m: float = 3.0
    fragment_max_travel_m: float = 1.0
    reacquire_s: float = 2.0
    reacquire_gate_m: float = 2.0
    car_min_area_m2: float = 5.0
    car_min_speed_mps: float = 3.0
    person_min_area_m2: float = 0.5
    warm_c: float = 18.0
    car_footprint: bool = True
    car_length_m: float = 4.4
    car_width_m: float = 1.8
    car_ref_offset_m: float = 0.0
    person_ref_offset_m: float = 0.15

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("bool",):
                if not isinstance(v, bool):
                    raise InvalidInputError(f"fusion.{f.name} must be true or false, got {v!r}")
                continue
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise InvalidInputError(f"fusion.{f.name} must be a finite number, got {v!r}")
            if f.type == "int" and (
                not float(v).is_integer() or v < (0 if f.name == "max_misses" else 1)
            ):
                raise InvalidInputError(f"fusion.{f.name} must be an int >= 1, got {v!r}")
        if not 0 < self.gate_probability < 1:
            raise InvalidInputError(
                f"fusion.gate_probability must be in (0, 1), got {self.gate_probability}"
            )
        for name in ("gate_m", "model_sigma_m", "accel_std_mps2", "min_sigma_m", "park_gate_m"):
            if getattr(self, name) <= 0:
                raise InvalidInputError(f"fusion.{name} must be > 0, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any]) -> FusionConfig:
        """From the config's ``fusion`` section; unknown keys are errors."""
        names = [f.name for f in fields(cls)]
        bad = [k for k in doc if k not in names]
        if bad:
            raise InvalidInputError(
                f"unknown key(s) {', '.join(map(repr, bad))} in fusion: allowed are "
                f"{', '.join(names)}"
            )
        kwargs: dict[str, Any] = {}
        for f in fields(cls):
            if f.name in doc:
                v = doc[f.name]
                kwargs[f.name] = (
                    int(v)
                    if f.type == "int"
                    and isinstance(v, int | float)
                    and not isinstance(v, bool)
                    and float(v).is_integer()
                    else v
                )
        return cls(**kwargs)
