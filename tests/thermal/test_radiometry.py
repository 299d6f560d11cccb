"""Radiometric models: known values from the formulas, exact inverses, domains, YAML."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.tolerances import (
    RADIOMETRY_KNOWN_VALUE_C,
    RADIOMETRY_ROUND_TRIP_C,
    RADIOMETRY_ROUND_TRIP_COUNTS,
)
from thermokit import InvalidInputError
from thermokit.thermal import (
    LeptonRadiometry,
    LinearRadiometry,
    PlanckRadiometry,
    Radiometry,
    radiometry_from_dict,
)

# A typical FLIR A-series / SC660 set, as stored in the files' metadata (ExifTool Planck*).
PR1, PR2, PB, PF, PO = 21106.77, 0.012545, 1501.0, 1.0, -7340.0


def flir() -> PlanckRadiometry:
    return PlanckRadiometry(PR1, PR2, PB, PF, PO)


def planck_c_by_hand(counts: float, e: float = 1.0, t_refl_c: float = 20.0) -> float:
    """ExifTool / Thermimage raw2temp with transmission 1, written out with math only."""
    s_refl = PR1 / (PR2 * (math.exp(PB / (t_refl_c + 273.15)) - PF))
    s_obj = (counts + PO - (1.0 - e) * s_refl) / e
    return PB / math.log(PR1 / (PR2 * s_obj) + PF) - 273.15


ALL_MODELS = [
    LinearRadiometry(0.04, -273.15),
    LeptonRadiometry(),
    LeptonRadiometry(0.1),
    flir(),
    PlanckRadiometry(PR1, PR2, PB, PF, PO, emissivity=0.95, reflected_temperature_c=25.0),
]


# --- known values -------------------------------------------------------------------------


def test_linear_known_values() -> None:
    model = LinearRadiometry(gain_c_per_count=0.04, offset_c=-273.15)
    # 7500 counts * 0.04 °C/count - 273.15 °C = 26.85 °C
    assert model.celsius_from_counts(7500) == pytest.approx(26.85, abs=RADIOMETRY_KNOWN_VALUE_C)
    # (26.85 + 273.15) / 0.04 = 7500
    assert model.counts_from_celsius(26.85) == pytest.approx(7500.0, abs=1e-9)


def test_lepton_known_values() -> None:
    # TLinear high gain: 29815 cK = 298.15 K = 25 °C; low gain: 3000 dK = 300 K = 26.85 °C
    assert LeptonRadiometry().celsius_from_counts(29815) == pytest.approx(
        25.0, abs=RADIOMETRY_KNOWN_VALUE_C
    )
    assert LeptonRadiometry(0.1).celsius_from_counts(3000) == pytest.approx(
        26.85, abs=RADIOMETRY_KNOWN_VALUE_C
    )
    assert LeptonRadiometry().counts_from_celsius(0.0) == pytest.approx(27315.0, abs=1e-9)


def test_planck_known_value_matches_the_formula_by_hand() -> None:
    model = flir()
    got = float(model.celsius_from_counts(18109))
    assert got == pytest.approx(planck_c_by_hand(18109.0), abs=RADIOMETRY_KNOWN_VALUE_C)
    # Worked out on paper: 18109 - 7340 = 10769; 21106.77 / (0.012545 * 10769) + 1 = 157.235;
    # 1501 / ln(157.235) = 296.77 K = 23.62 °C (room temperature, as in Thermimage's example).
    assert got == pytest.approx(23.62, abs=0.01)


def test_planck_inverse_known_value() -> None:
    # 20 °C: 21106.77 / (0.012545 * (exp(1501 / 293.15) - 1)) + 7340
    expected = PR1 / (PR2 * (math.exp(PB / 293.15) - PF)) - PO
    assert flir().counts_from_celsius(20.0) == pytest.approx(expected, rel=1e-12)


def test_planck_emissivity_known_value_and_direction() -> None:
    model = PlanckRadiometry(PR1, PR2, PB, PF, PO, emissivity=0.9, reflected_temperature_c=20.0)
    got = float(model.celsius_from_counts(20000))
    assert got == pytest.approx(
        planck_c_by_hand(20000.0, e=0.9, t_refl_c=20.0), abs=RADIOMETRY_KNOWN_VALUE_C
    )
    # A grey object warmer than its surroundings is warmer than its black-body reading.
    assert got > float(flir().celsius_from_counts(20000)) + 1.0


def test_planck_emissivity_one_ignores_reflected_temperature() -> None:
    counts = np.array([9000.0, 15000.0, 40000.0])
    a = PlanckRadiometry(PR1, PR2, PB, PF, PO, reflected_temperature_c=-30.0)
    np.testing.assert_array_equal(a.celsius_from_counts(counts), flir().celsius_from_counts(counts))


# --- shapes and dtypes --------------------------------------------------------------------


@pytest.mark.parametrize("model", ALL_MODELS, ids=lambda m: m.to_dict()["kind"])
@pytest.mark.parametrize("shape", [(), (0,), (7,), (3, 4)])
def test_shapes_and_dtypes(model: Radiometry, shape: tuple[int, ...]) -> None:
    counts = np.full(shape, 12000, dtype=np.uint16)
    temperature_c = model.celsius_from_counts(counts)
    assert temperature_c.shape == shape
    assert temperature_c.dtype == np.float32
    back = model.counts_from_celsius(temperature_c)
    assert back.shape == shape
    assert back.dtype == np.float64


@pytest.mark.parametrize("model", ALL_MODELS, ids=lambda m: m.to_dict()["kind"])
def test_is_a_radiometry(model: Radiometry) -> None:
    assert isinstance(model, Radiometry)


# --- round trips --------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(
    temperature_c=st.lists(st.floats(-40.0, 190.0), min_size=1, max_size=20),
    gain=st.floats(0.001, 1.0),
    offset_c=st.floats(-300.0, 100.0),
)
def test_linear_round_trip(temperature_c: list[float], gain: float, offset_c: float) -> None:
    model = LinearRadiometry(gain, offset_c)
    t = np.array(temperature_c)
    back = model.celsius_from_counts(model.counts_from_celsius(t))
    np.testing.assert_allclose(back, t, atol=RADIOMETRY_ROUND_TRIP_C)


@settings(max_examples=60, deadline=None)
@given(
    temperature_c=st.lists(st.floats(-273.15, 380.0), min_size=1, max_size=20),
    resolution_k=st.sampled_from([0.01, 0.1]),
)
def test_lepton_round_trip(temperature_c: list[float], resolution_k: float) -> None:
    model = LeptonRadiometry(resolution_k)
    t = np.array(temperature_c)
    back = model.celsius_from_counts(model.counts_from_celsius(t))
    np.testing.assert_allclose(back, t, atol=RADIOMETRY_ROUND_TRIP_C)
    counts = model.counts_from_celsius(t)
    np.testing.assert_allclose(
        model.counts_from_celsius(model.celsius_from_counts(counts)),
        counts,
        atol=RADIOMETRY_ROUND_TRIP_COUNTS,
    )


@settings(max_examples=80, deadline=None)
@given(
    temperature_c=st.lists(st.floats(-40.0, 190.0), min_size=1, max_size=20),
    emissivity=st.floats(0.5, 1.0),
    reflected_c=st.floats(-20.0, 60.0),
)
def test_planck_round_trip_celsius(
    temperature_c: list[float], emissivity: float, reflected_c: float
) -> None:
    model = PlanckRadiometry(PR1, PR2, PB, PF, PO, emissivity, reflected_c)
    t = np.array(temperature_c)
    back = model.celsius_from_counts(model.counts_from_celsius(t))
    np.testing.assert_allclose(back, t, atol=RADIOMETRY_ROUND_TRIP_C)


@settings(max_examples=80, deadline=None)
@given(counts=st.lists(st.floats(7400.0, 65535.0), min_size=1, max_size=20))
def test_planck_round_trip_counts(counts: list[float]) -> None:
    model = flir()
    c = np.array(counts)
    back = model.counts_from_celsius(model.celsius_from_counts(c))
    np.testing.assert_allclose(back, c, atol=RADIOMETRY_ROUND_TRIP_COUNTS)


# --- domains and bad input ----------------------------------------------------------------


def test_planck_counts_below_the_offset_are_refused_with_the_range() -> None:
    # counts + PO <= 0 means no signal: the log would be of a negative number.
    with pytest.raises(InvalidInputError, match=r"valid range \(7340, inf\)"):
        flir().celsius_from_counts(np.array([12000, 7000]))


def test_planck_f_below_one_has_an_upper_count_limit() -> None:
    model = PlanckRadiometry(PR1, PR2, PB, 0.5, PO)
    _, hi = model.valid_counts
    # ln(PR1 / (PR2 S) + PF) > 0 needs S < PR1 / (PR2 (1 - PF))
    assert hi == pytest.approx(PR1 / (PR2 * 0.5) - PO)
    assert np.isfinite(model.celsius_from_counts(hi - 100.0))
    with pytest.raises(InvalidInputError, match="valid range"):
        model.celsius_from_counts(hi + 1.0)


def test_planck_f_above_one_has_an_upper_temperature_limit() -> None:
    model = PlanckRadiometry(PR1, PR2, PB, 2.0, PO)
    t_max_c = PB / math.log(2.0) - 273.15
    assert model.valid_temperature_c[1] == pytest.approx(t_max_c)
    with pytest.raises(InvalidInputError, match="valid range"):
        model.counts_from_celsius(t_max_c + 1.0)


def test_below_absolute_zero_is_refused() -> None:
    with pytest.raises(InvalidInputError, match="valid range"):
        flir().counts_from_celsius(-300.0)
    with pytest.raises(InvalidInputError, match="valid range"):
        LeptonRadiometry().counts_from_celsius(-274.0)
    with pytest.raises(InvalidInputError, match="valid range"):
        LeptonRadiometry().celsius_from_counts(-1)


@pytest.mark.parametrize("model", ALL_MODELS, ids=lambda m: m.to_dict()["kind"])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_non_finite_input_is_refused(model: Radiometry, bad: float) -> None:
    with pytest.raises(InvalidInputError, match="non-finite"):
        model.celsius_from_counts(np.array([12000.0, bad]))
    with pytest.raises(InvalidInputError, match="non-finite"):
        model.counts_from_celsius(np.array([20.0, bad]))


@pytest.mark.parametrize("model", ALL_MODELS, ids=lambda m: m.to_dict()["kind"])
def test_non_numeric_input_is_refused(model: Radiometry) -> None:
    with pytest.raises(InvalidInputError, match="real numeric"):
        model.celsius_from_counts(np.array(["12000"]))
    with pytest.raises(InvalidInputError, match="real numeric"):
        model.counts_from_celsius(np.array([1 + 2j]))


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: LinearRadiometry(0.0, 0.0), "gain_c_per_count must be > 0"),
        (lambda: LinearRadiometry(0.04, math.nan), "offset_c must be a finite"),
        (lambda: LeptonRadiometry(0.05), "resolution_k must be one of"),
        (lambda: PlanckRadiometry(-PR1, PR2, PB, PF, PO), "r1 must be > 0"),
        (lambda: PlanckRadiometry(PR1, PR2, PB, -1.0, PO), "PlanckF"),
        (lambda: PlanckRadiometry(PR1, PR2, PB, PF, PO, emissivity=0.0), "emissivity"),
        (lambda: PlanckRadiometry(PR1, PR2, PB, PF, PO, emissivity=1.2), "emissivity"),
        (lambda: PlanckRadiometry(PR1, PR2, PB, PF, PO, 0.9, -280.0), "reflected_temperature_c"),
    ],
)
def test_bad_parameters(build: object, match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        build()  # type: ignore[operator]


# --- dict / YAML --------------------------------------------------------------------------


@pytest.mark.parametrize("model", ALL_MODELS, ids=lambda m: m.to_dict()["kind"])
def test_dict_and_yaml_round_trip(model: Radiometry) -> None:
    d = model.to_dict()
    assert d["kind"] in {"linear", "lepton", "planck"}
    again = radiometry_from_dict(yaml.safe_load(yaml.safe_dump(d)))
    assert again == model
    counts = np.array([9000, 20000, 30000])
    np.testing.assert_array_equal(
        again.celsius_from_counts(counts), model.celsius_from_counts(counts)
    )


def test_planck_dict_keeps_emissivity() -> None:
    d = PlanckRadiometry(PR1, PR2, PB, PF, PO, 0.93, 31.0).to_dict()
    assert d == {
        "kind": "planck",
        "r1": PR1,
        "r2": PR2,
        "b": PB,
        "f": PF,
        "o": PO,
        "emissivity": 0.93,
        "reflected_temperature_c": 31.0,
    }


@pytest.mark.parametrize(
    ("d", "match"),
    [
        ({"kind": "sony"}, r"unknown radiometry kind 'sony': expected one of \['lepton'"),
        ({"gain_c_per_count": 1.0}, "needs a 'kind' key"),
        ({"kind": "linear", "gain": 1.0, "offset_c": 0.0}, "bad parameters for 'linear'"),
        ({"kind": "lepton", "resolution_k": 0.3}, "resolution_k must be one of"),
    ],
)
def test_from_dict_errors(d: dict[str, object], match: str) -> None:
    with pytest.raises(InvalidInputError, match=match):
        radiometry_from_dict(d)  # type: ignore[arg-type]
