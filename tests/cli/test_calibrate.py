"""``thermokit calibrate intrinsics|rig`` through typer's CliRunner on a small drawn recording.

The recording is ray-cast with ``tests/calib/_drawn.py`` (independent of the code under
test) for two neighbouring PanoTherm cameras (few renders keep it fast): per camera a few
single views, and views where both cameras see the whole board at the same instant; the
true rig is known. The 4-camera ring is covered with exact points in tests/calib/test_rig.py.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.calib._drawn import random_pose, render_board
from tests.calib.test_rig import _pair_pose
from thermokit import CalibrationError, InvalidInputError
from thermokit.boards import BoardSpec
from thermokit.camera import PinholeCamera, Rig, load
from thermokit.cli import app
from thermokit.geometry import invert_transform, rotation_angle_rad
from thermokit.io import Recording, write_image
from thermokit.sim import panotherm_rig
from thermokit.thermal import ThermalFrame

runner = CliRunner(env={"COLUMNS": "200"})
BOARD = BoardSpec.parse("acircles:4x11:30mm")
SINGLE_VIEWS = 6
PAIR_VIEWS = 4
# With the true intrinsics (detected points, 4 pair views): the rig itself is accurate.
CLI_RIG_ROTATION_DEG = 0.5
CLI_RIG_TRANSLATION_M = 0.01
# Intrinsics from only 10 views per camera are poorly constrained (the result carries
# warnings), so these only catch gross errors of the glue (wrong camera, swapped axes, units);
# the accuracy targets are measured by benchmarks/bench_calib_*.py and test_rig.py.
CLI_GROSS_ROTATION_DEG = 5.0
CLI_GROSS_TRANSLATION_M = 0.1
CLI_GROSS_FOCAL_REL = 0.1


@pytest.fixture(scope="module")
def drawn(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Rig]:
    rng = np.random.default_rng(2026)
    full = panotherm_rig(rng)
    rig = Rig({c: full[c] for c in ("cam0", "cam1")},
              {c: full.rig_from_cam[c] for c in ("cam0", "cam1")})  # fmt: skip
    folder = tmp_path_factory.mktemp("cal") / "rec"
    names = rig.names
    plan: list[dict[str, np.ndarray]] = []  # per instant: camera → cam_from_board
    for c in names:
        for _ in range(SINGLE_VIEWS):
            plan.append({c: random_pose(rig[c], BOARD, rng, distance_m=(0.5, 1.2))})
    for _ in range(PAIR_VIEWS):
        rig_from_board = _pair_pose(rig, "cam0", "cam1", rng)
        plan.append({c: rig.cam_from_rig(c) @ rig_from_board for c in names})
    with Recording.create(folder, dict(rig.cameras), metadata={"board": str(BOARD)}) as rec:
        for i, instant in enumerate(plan):
            for c, pose in instant.items():
                image, _ = render_board(rig[c], BOARD, pose, rng)
                rec.append(ThermalFrame(image, None, c, i, float(i)))
    return folder, rig


def test_rig_from_recording(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    folder, truth = drawn
    out, report = tmp_path / "rig.yaml", tmp_path / "report"
    result = runner.invoke(app, ["calibrate", "rig", str(folder), "--board", str(BOARD),
                                 "-o", str(out), "--report", str(report)])  # fmt: skip
    assert result.exit_code == 0, (result.output, result.exception)
    assert "loop closure" in result.output and "RMS" in result.output
    rig = load(out)
    assert isinstance(rig, Rig) and rig.names == truth.names
    for c in truth.names:
        est, true = rig.cam_from_cam("cam0", c), truth.cam_from_cam("cam0", c)
        err_deg = np.rad2deg(rotation_angle_rad(invert_transform(true) @ est))
        assert err_deg <= CLI_GROSS_ROTATION_DEG
        assert np.linalg.norm(est[:3, 3] - true[:3, 3]) <= CLI_GROSS_TRANSLATION_M
        assert (report / c / "summary.md").is_file()
        # the rig carries the intrinsics calibrated (and saved) per camera, refined with the
        # rig under their own uncertainty: close, not identical
        cam = load(report / f"{c}.yaml")
        assert isinstance(cam, PinholeCamera)
        np.testing.assert_allclose(rig[c].K, cam.K, rtol=0.02)
        assert not np.array_equal(rig[c].K, cam.K)
    assert "Rig calibration" in (report / "summary.md").read_text()
    assert (report / "rig_top_down.png").is_file()


def test_rig_with_given_intrinsics(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    folder, truth = drawn
    from thermokit.camera import save

    for c in truth.names:
        save(truth[c], tmp_path / f"{c}.yaml", camera_id=c)
    out = tmp_path / "rig.yaml"
    result = runner.invoke(app, ["calibrate", "rig", str(folder), "--board", str(BOARD),
                                 "-o", str(out), "--intrinsics", str(tmp_path)])  # fmt: skip
    assert result.exit_code == 0, (result.output, result.exception)
    assert "views used / rejected" not in result.output  # none calibrated
    # files without a covariance (saved from a plain camera): used as they are
    assert "fixed (no covariance in the file): cam0, cam1" in result.output
    rig = load(out)
    assert isinstance(rig, Rig)
    est, true = rig.cam_from_cam("cam0", "cam1"), truth.cam_from_cam("cam0", "cam1")
    assert np.rad2deg(rotation_angle_rad(invert_transform(true) @ est)) <= CLI_RIG_ROTATION_DEG
    assert np.linalg.norm(est[:3, 3] - true[:3, 3]) <= CLI_RIG_TRANSLATION_M
    # the table's heading: the optical axis about cam0's vertical (−y), cam1 is ~90° away
    row = next(line for line in result.output.splitlines() if line.startswith("│ cam1"))
    heading = float(row.split("│")[4])
    axis = true[:3, 2]  # cam1's optical axis in cam0's frame (true = cam0_from_cam1)
    assert abs(heading - np.rad2deg(np.arctan2(axis[0], axis[2]))) <= 0.5
    assert 60 <= abs(heading) <= 120


def test_rig_refines_saved_intrinsics_under_their_covariance(
    drawn: tuple[Path, Rig], tmp_path: Path
) -> None:
    """Intrinsics saved by `calibrate intrinsics` keep their covariance.

    `calibrate rig --intrinsics` refines them with the rig (close to, not equal to the files),
    and --fixed-intrinsics keeps them exactly.
    """
    folder, truth = drawn
    cams = tmp_path / "intrinsics"
    for c in truth.names:
        args = ["calibrate", "intrinsics", str(folder), "--camera", c, "--board", str(BOARD),
                "-o", str(cams / f"{c}.yaml")]  # fmt: skip
        result = runner.invoke(app, args)
        assert result.exit_code == 0, (result.output, result.exception)
    for fixed, expect in ((False, "refined with the rig under their saved covariance"),
                          (True, "fixed (--fixed-intrinsics)")):  # fmt: skip
        out = tmp_path / f"rig_{fixed}.yaml"
        args = ["calibrate", "rig", str(folder), "--board", str(BOARD), "-o", str(out),
                "--intrinsics", str(cams)] + (["--fixed-intrinsics"] if fixed else [])  # fmt: skip
        result = runner.invoke(app, args)
        assert result.exit_code == 0, (result.output, result.exception)
        assert expect in result.output and "cam0, cam1" in result.output
        rig = load(out)
        assert isinstance(rig, Rig)
        for c in truth.names:
            saved = load(cams / f"{c}.yaml")
            assert isinstance(saved, PinholeCamera)
            if fixed:
                np.testing.assert_array_equal(rig[c].K, saved.K)
            else:
                np.testing.assert_allclose(rig[c].K, saved.K, rtol=0.02)
                assert not np.array_equal(rig[c].K, saved.K)


def test_intrinsics_from_recording_camera(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    folder, truth = drawn
    out = tmp_path / "cam1.yaml"
    result = runner.invoke(app, ["calibrate", "intrinsics", str(folder), "--camera", "cam1",
                                 "--board", str(BOARD), "-o", str(out)])  # fmt: skip
    assert result.exit_code == 0, (result.output, result.exception)
    assert "views used / rejected" in result.output
    cam = load(out)
    assert isinstance(cam, PinholeCamera)
    assert abs(cam.fx / truth["cam1"].fx - 1) <= CLI_GROSS_FOCAL_REL


def test_intrinsics_from_png_glob(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    folder, truth = drawn
    frames = list(Recording.open(folder).frames("cam0"))
    for f in frames:
        write_image(tmp_path / f"view_{f.frame_index:03d}.png", f.image)
    for k in (1, 2):  # no board: rejected, counted on the console without --report
        write_image(tmp_path / f"view_blank{k}.png", np.full_like(frames[0].image, 1000 * k))
    out = tmp_path / "cam0.yaml"
    result = runner.invoke(app, ["calibrate", "intrinsics", str(tmp_path / "view_*.png"),
                                 "--board", str(BOARD), "-o", str(out),
                                 "--report", str(tmp_path / "rep")])  # fmt: skip
    assert result.exit_code == 0, (result.output, result.exception)
    assert f"rejected 2 of {len(frames) + 2} views:" in result.output
    (count,) = [line for line in result.output.splitlines() if line.startswith("     2 × ")]
    assert "view_blank" not in count  # a reason, not a file
    summary = (tmp_path / "rep" / "summary.md").read_text()
    for k in (1, 2):  # each rejected file named once on its line
        (line,) = [x for x in summary.splitlines() if f"view_blank{k}.png" in x]
        assert line.count("view_blank") == 1, line
    cam = load(out)
    assert isinstance(cam, PinholeCamera)
    assert abs(cam.fx / truth["cam0"].fx - 1) <= CLI_GROSS_FOCAL_REL
    for name in (
        "summary.md",
        "per_view_rms.png",
        "coverage.png",
        "distortion.png",
        "uncertainty.png",
    ):
        assert (tmp_path / "rep" / name).is_file(), name


def test_cli_errors(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    folder, _ = drawn
    result = runner.invoke(app, ["calibrate", "intrinsics", str(folder), "--board", str(BOARD),
                                 "-o", str(tmp_path / "c.yaml")])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError)
    assert "pass --camera" in str(result.exception)
    missing = str(tmp_path / "none_*.png")
    result = runner.invoke(app, ["calibrate", "intrinsics", missing, "--board", str(BOARD),
                                 "-o", str(tmp_path / "c.yaml")])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError) and "no images match" in str(
        result.exception
    )
    # the wrong board: nothing found, the message says what to check
    result = runner.invoke(app, ["calibrate", "rig", str(folder), "--board", "acircles:5x9:30mm",
                                 "-o", str(tmp_path / "r.yaml")])  # fmt: skip
    assert isinstance(result.exception, CalibrationError)
    assert "board spec" in str(result.exception)


def test_no_circle_bias_reaches_every_solver(
    drawn: tuple[Path, Rig], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--no-circle-bias`` (features that are not flat disks) turns the centre correction off.

    Off in the per-camera intrinsics and in the joint rig step; the default keeps it on.
    """
    import thermokit.calib._intrinsics as intr
    import thermokit.cli._calibrate as cli

    seen: list[tuple[str, bool]] = []

    def spy(name: str, fn):  # type: ignore[no-untyped-def]
        def call(*args, **kwargs):  # type: ignore[no-untyped-def]
            seen.append((name, kwargs["circle_bias"]))
            return fn(*args, **kwargs)

        return call

    monkeypatch.setattr(intr, "calibrate_detections", spy("intrinsics", intr.calibrate_detections))
    monkeypatch.setattr(cli, "calibrate_rig", spy("rig", cli.calibrate_rig))
    folder, _ = drawn
    for flag, expected in (("--no-circle-bias", False), ("--circle-bias", True)):
        seen.clear()
        result = runner.invoke(app, ["calibrate", "rig", str(folder), "--board", str(BOARD),
                                     "-o", str(tmp_path / "r.yaml"), flag])  # fmt: skip
        assert result.exit_code == 0, (result.output, result.exception)
        assert seen == [("intrinsics", expected)] * 2 + [("rig", expected)]
        seen.clear()
        result = runner.invoke(app, ["calibrate", "intrinsics", str(folder), "--camera", "cam0",
                                     "--board", str(BOARD), "-o", str(tmp_path / "c.yaml"),
                                     flag])  # fmt: skip
        assert result.exit_code == 0, (result.output, result.exception)
        assert seen == [("intrinsics", expected)]


def test_false_colour_pngs_are_inverted_and_said_so(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from thermokit.cli._calibrate import _gather_images
    from thermokit.thermal import palette_lut

    grey = np.tile(np.arange(256, dtype=np.uint8), (4, 1))
    for i in range(3):
        write_image(tmp_path / f"v{i}.png", palette_lut("ironbow")[grey])
    images, names = _gather_images([str(tmp_path / "v*.png")], None)
    assert names == ["v0.png", "v1.png", "v2.png"]
    for image in images:
        np.testing.assert_array_equal(image, grey)
    out = " ".join(capsys.readouterr().out.split())
    assert "inverted the ironbow palette (median error 0.0/255) on 3 images" in out


class _Seen(Exception):
    pass


def test_polarity_reaches_detection(
    drawn: tuple[Path, Rig], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``--polarity`` (advised by the "no board found" message) reaches every detection."""
    import thermokit.calib._views as views

    seen: list[str] = []

    def spy(*args, **kwargs):  # type: ignore[no-untyped-def]
        seen.append(kwargs["polarity"])
        raise _Seen

    monkeypatch.setattr(views, "find_board", spy)
    folder, _ = drawn
    for cmd in (["rig", str(folder)], ["intrinsics", str(folder), "--camera", "cam0"]):
        seen.clear()
        args = [*cmd, "--board", str(BOARD), "-o", str(tmp_path / "c.yaml")]
        result = runner.invoke(app, ["calibrate", *args, "--polarity", "inverted"])
        assert isinstance(result.exception, _Seen), result.output
        assert seen and set(seen) == {"inverted"}
    seen.clear()
    result = runner.invoke(app, ["calibrate", "intrinsics", str(folder), "--camera", "cam0",
                                 "--board", str(BOARD), "-o", str(tmp_path / "c.yaml"),
                                 "--polarity", "upside-down"])  # fmt: skip
    assert isinstance(result.exception, InvalidInputError)
    assert "auto, normal, inverted" in str(result.exception) and not seen


def test_fix_holds_a_distortion_term(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    folder, _ = drawn
    out = tmp_path / "cam0.yaml"
    args = ["calibrate", "intrinsics", str(folder), "--camera", "cam0", "--board", str(BOARD),
            "-o", str(out)]  # fmt: skip
    result = runner.invoke(app, [*args, "--fix", "k3", "--fix", "p1", "--fix", "p2"])
    assert result.exit_code == 0, (result.output, result.exception)
    cam = load(out)
    assert isinstance(cam, PinholeCamera)
    k1, _k2, p1, p2, k3 = cam.distortion.coefficients
    assert k3 == 0.0 and p1 == 0.0 and p2 == 0.0 and k1 != 0.0
    result = runner.invoke(app, [*args, "--fix", "k5"])
    assert isinstance(result.exception, InvalidInputError)
    assert "radtan5 model are k1, k2, p1, p2, k3" in str(result.exception)
    # the saved covariance has zero rows for the fixed terms: the rig holds them
    cams = tmp_path / "intrinsics"
    for c in ("cam0", "cam1"):
        args = ["calibrate", "intrinsics", str(folder), "--camera", c, "--board", str(BOARD),
                "-o", str(cams / f"{c}.yaml"), "--fix", "k3"]  # fmt: skip
        assert runner.invoke(app, args).exit_code == 0
    rig_args = ["rig", str(folder), "--board", str(BOARD), "-o", str(tmp_path / "rig.yaml")]
    result = runner.invoke(app, ["calibrate", *rig_args, "--intrinsics", str(cams)])
    assert result.exit_code == 0, (result.output, result.exception)
    assert "refined with the rig under their saved covariance" in result.output
    rig = load(tmp_path / "rig.yaml")
    assert isinstance(rig, Rig)
    for c in ("cam0", "cam1"):
        assert rig[c].distortion.coefficients[4] == 0.0  # held exactly (σ(k3) is ~0.1 when free)


def test_rig_fix_holds_a_term_in_every_camera(drawn: tuple[Path, Rig], tmp_path: Path) -> None:
    """``calibrate rig --fix k3`` holds k3 at zero in the per-camera and the joint step."""
    folder, _ = drawn
    out = tmp_path / "rig.yaml"
    args = ["calibrate", "rig", str(folder), "--board", str(BOARD), "-o", str(out)]
    result = runner.invoke(app, [*args, "--fix", "k3"])
    assert result.exit_code == 0, (result.output, result.exception)
    rig = load(out)
    assert isinstance(rig, Rig)
    for c in rig.names:
        k1, *_, k3 = rig[c].distortion.coefficients
        assert k3 == 0.0 and k1 != 0.0
    result = runner.invoke(app, [*args, "--fix", "k5"])  # not a radtan5 term
    assert isinstance(result.exception, InvalidInputError)
    assert "radtan5 model are k1, k2, p1, p2, k3" in str(result.exception)
    result = runner.invoke(app, [*args, "--fix", "k3", "--intrinsics", str(tmp_path)])
    assert isinstance(result.exception, InvalidInputError)
    assert "calibrate intrinsics --fix" in str(result.exception)


def test_intrinsics_output_reads_at_80_columns() -> None:
    """Warnings are whole sentences at 80 columns, not one word per line of a table column."""
    from rich.console import Console

    from tests.calib.test_intrinsics import PANOTHERM, _views
    from thermokit.calib import calibrate_detections
    from thermokit.cli._calibrate import _intrinsics_table, _warn

    result = calibrate_detections(_views(PANOTHERM, 8, seed=4), "radtan5")
    assert result.warnings
    console = Console(width=80, record=True)
    console.print(_intrinsics_table({"cam0": result}))
    _warn(console, result.warnings, "cam0")
    text = console.export_text()
    lines = text.splitlines()
    assert max(len(line) for line in lines) <= 80
    flat = " ".join(text.split())
    for w in result.warnings:
        assert " ".join(w.split()) in flat, w  # its lines follow each other: readable
        words = set(w.split())
        for line in lines:  # no line (nor table cell) holds a single word of it
            for cell in line.split("│"):
                mine = [x for x in cell.split() if x in words]
                assert len(mine) != 1 or len(cell.split()) > 1, line
