"""The one place where test tolerances live (DESIGN.md, Tests).

Fix a flaky test with better data, never by loosening a number here.
"""

# camera models
PROJECT_PARITY_PX = 1e-6  # thermokit project vs cv2.projectPoints / cv2.fisheye.projectPoints
ROUND_TRIP_PX = 1e-6  # project(unproject(uv)) == uv
RAY_ROUND_TRIP = 1e-9  # unproject(project(ray)) == ray (unit vectors, radians ~ same)
UNDISTORT_MAP_PX = 1e-3  # our undistortion maps vs cv2.initUndistortRectifyMap (float32 maps)

# geometry
TRANSFORM_ATOL = 1e-9  # inv(A) @ A == I, rvec/quaternion round trips
HOMOGRAPHY_PX = 1e-6  # exact correspondences, fit then apply

# calibration files
CALIB_FILE_ATOL = 1e-12  # K / distortion written and read back (YAML keeps 17 significant digits)

# radiometry
RADIOMETRY_ROUND_TRIP_C = 1e-3  # celsius -> counts (float) -> celsius

# thermal: radiometry, AGC, palettes (tests/thermal, tests/io, tests/cli/test_palette.py)
# °C outputs are float32 (~1e-5 °C resolution at 300 °C); a count is 1, so these are far below it.
RADIOMETRY_ROUND_TRIP_COUNTS = 0.02  # counts -> celsius (float32) -> counts (float)
RADIOMETRY_KNOWN_VALUE_C = 1e-4  # model vs the formula evaluated by hand in float64
