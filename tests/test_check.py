"""The shared input checks of ``thermokit._check`` that several layers use."""

from __future__ import annotations

import pytest

from thermokit import InvalidInputError, ThermokitError
from thermokit._check import check_rig_cameras


def test_cameras_of_the_rig_pass_in_any_order_and_number() -> None:
    check_rig_cameras(["cam2", "cam0"], ("cam0", "cam1", "cam2"), "frame set")
    check_rig_cameras([], ("cam0",), "frame set")


def test_a_camera_outside_the_rig_is_named_with_the_rig_and_the_hint() -> None:
    with pytest.raises(
        InvalidInputError,
        match=r"recording has camera\(s\) \['cam7', 'x'\] that are not in the rig "
        r"\(cam0, cam1\): check the rig file",
    ) as info:
        check_rig_cameras(
            ["cam0", "cam7", "x"], ("cam0", "cam1"), "recording", "check the rig file"
        )
    assert isinstance(info.value, ThermokitError)
