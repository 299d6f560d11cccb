"""The one place where test tolerances live (CONTRIBUTING.md, Tests).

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

# --- detection / tracking (thermokit.detect, thermokit.track) ---------------------------------
MOT_ROUND_TRIP_PX = 1e-3  # write_mot (3 decimals, <= 5e-4) -> read_mot, float32 boxes < 1e4 px
MOT_ROUND_TRIP_CONF = 1e-6  # confidence written with 6 decimals
KALMAN_ATOL = 1e-9  # hand-computed Kalman mean / covariance entries (float64)
IOU_ATOL = 1e-12  # hand-computed IoU (float64 boxes)
ONNX_BOX_PX = 1e-3  # boxes decoded from a float32 model output and un-letterboxed
BOX_IOU_FOUND = 0.7  # a detected person's box vs the true silhouette box (synthetic scene)
GROUND_POSITION_M = 0.2  # GroundTracker position vs truth, 0.1 m noise, after 30 updates
GROUND_VELOCITY_MPS = 0.15  # GroundTracker velocity vs truth, same run
MOT_PARITY = 1e-6  # evaluate_mot vs trackeval's own MOT15 pipeline (same boxes)

# --- PanoTherm app and views (tests/apps/panotherm, tests/viz) --------------------------------
RADAR_DOT_PX = 1.0  # centroid of a drawn track dot vs its documented pixel (integer centres, AA)
VIDEO_CODEC_LEVELS = 12  # a flat colour through mp4v (lossy, 8-bit) and back, per channel

# ----------------------------------------------------------------------------- simulator
# (thermokit.sim: renderer, sensor model, ground truth; tests/sim, tests/io/test_recording.py)
SIM_CORNER_PX = 0.3  # ground-truth corners / centres vs what is measured on noise-free renders
SIM_SILHOUETTE_PX = 0.05  # anti-aliased sphere silhouette radius vs the analytic one
SIM_PIXEL_RESPONSE_REL = 0.01  # rendered pixels vs a 32x-sampled reference, of the contrast
SIM_DEPTH_REL = 1e-5  # rendered ray length vs analytic (float32 renderer)
SIM_BACKEND_DEPTH_REL = 1e-4  # numba vs numpy backends (float32 vs float64 intermediate maths)
SIM_NETD_REL = 0.05  # measured temporal noise std vs the NETD set
SIM_BOX_PX = 1.0  # ground-truth MOT box sides vs the rendered object's pixel extent
SIM_FRAME_RATE_REL = 0.01  # median frame interval vs 1 / frame_rate_hz

# --- panoramas, localisation, registration (pano / localize / calib.registration) ---
STITCH_COORD_PX = 0.05  # coordinate-encoded frames: stitched (u, v) vs own pixel (1/32-px maps)
STITCH_SCENE_C = 0.05  # smooth analytic scene, float32 °C stitch (blending included) vs truth
SEAM_5M_PX = 0.5  # target: seam misalignment of a point 5 m away (projection radius 5 m)
EQUALIZE_RESIDUAL_LEVELS = 1.5  # 8-bit seam mean |Δ| left after equalisation (LUT rounding)
EQUALIZE_GAIN_REL = 0.02  # recovered gain ratios between cameras vs the applied ones
LOCALIZE_GEOMETRY_REL = 1e-3  # boxes from the exact stitch geometry: position / distance
SIGMA_MONTE_CARLO_REL = 0.25  # propagated position sigma vs Monte-Carlo std (2000 draws)
POSE_FROM_RAYS_M = 1e-8  # exact rays → pose (translation, metres)
POSE_FROM_RAYS_RAD = 1e-9  # exact rays → pose (rotation angle)
REGISTRATION_M = 0.01  # target: hood-marker registration translation error
REGISTRATION_DEG = 0.2  # target: hood-marker registration rotation error

# --- rig extrinsics (thermokit.calib.calibrate_rig; tests/calib/test_rig.py) ---
# exact projections + 0.1 px Gaussian noise, 4-camera PanoTherm rig, 16 overlap views per pair
RIG_ROTATION_DEG = 0.1  # cam0_from_cam_i rotation vs truth
RIG_TRANSLATION_M = 0.002  # cam0_from_cam_i translation vs truth
RIG_LOOP_CLOSURE_DEG = 0.05  # ring loop closure after the joint optimisation
RIG_RMS_NOISE_REL = 0.15  # joint RMS vs the noise RMS sqrt(2)·σ, relative

# --- PanoTherm pipeline and demo (tests/apps/panotherm/test_pipeline.py, demo/) ---
PIPELINE_LOCALIZATION_REL = 0.04  # median |xy − truth| / distance, detector boxes, true rig
VEHICLE_MASK_ROW_PX = 1.0  # vehicle mask boundary vs the bonnet edge computed by hand

# --- board detection and intrinsics (thermokit.calib; tests/calib/test_detect.py, ---
# --- test_validate.py, test_intrinsics.py) ---
# drawn boards (tests/calib/_drawn.py: ray-cast through the PanoTherm lens, σ 0.6 px blur,
# SNR ~50), detected points vs the true projections, over every point of a few views
DETECT_CIRCLES_RMS_PX = 0.15  # acircles / circles centres (measured 0.08–0.09)
DETECT_CHESS_RMS_PX = 0.1  # checkerboard corners (measured 0.05)
DETECT_MASK_RMS_PX = 0.12  # mask hole corners (measured 0.06–0.07)
# small oblique mask boards at the image edge (3-px holes: measured 0.10–0.14, whichever detector
# version finds them; 4-px holes 0.07–0.08): limited by the hole size, not the noise
DETECT_MASK_EDGE_RMS_PX = 0.16
DETECT_MAX_PX = 0.8  # worst single point of any kind (measured 0.66)
# ChArUco corners on the simulator's PanoTherm renders (tests/calib/test_charuco.py), whole and
# partial views 0.3–1 m, up to 55° tilt: OpenCV's cornerSubPix on the ×2–3 upsampled frame
DETECT_CHARUCO_RMS_PX = 0.4  # per view
DETECT_CHARUCO_MAX_PX = 1.0  # worst corner
VALIDATION_SCORE_MAX = 1.0  # a correct detection passes: local score ≤ 1 (exact points ≤ 0.5)
# exact projected board points + 0.1 px noise, 20 views, PanoTherm lens
INTR_FOCAL_REL = 0.003  # target: focal length error ≤ 0.3 %
INTR_PP_PX = 1.0  # target: principal point error ≤ 1 px
INTR_DENSE_PX = 0.6  # dense-grid difference est. vs true model inside the points' radius (0.45)
INTR_RMS_NOISE_REL = 0.1  # calibration RMS vs sqrt(2)·σ, relative
INTR_STD_AGREEMENT_REL = 0.15  # our Jacobian σ vs OpenCV's stdDeviationsIntrinsics (meas. 5 %)

# --- metric tracks (thermokit.track.GroundFilter, thermokit.localize.HeightMemory) ------------
FILTER_VELOCITY_MPS = 0.15  # GroundFilter velocity vs a walking person's, 0.15 m noise, 2 s in
REMEMBERED_HEIGHT_REL = 0.01  # feet hidden, exact boxes: position with the remembered height
REMEMBERED_SIZE_REL = 0.03  # same, height + width fused (the width is biased by parallax < 5 m)

# --- thermal SAR (thermokit.sar, tests/sar) -----------------------------------------------------
SAR_PLANE_TEMPERATURE_C = 0.05  # projected °C vs ray-cast truth, linear field on a plane
SAR_PLANE_Z_REL = 1e-4  # projector-frame z of the raster vs the ray-cast plane (relative)
SAR_BACKEND_TEMPERATURE_C = 1e-3  # compiled vs numpy backend, same pixels
SAR_BULB_THERMAL_PX = 1.0  # a bulb's true centre projected vs its hot pixel (thermal image)

# --- temporal calibration, de-jitter, thermal↔depth lines (tests/calib/test_temporal*.py, ---
# --- test_dejitter.py, test_lines_extrinsics.py; tests/calib/_timesim.py, _boxroom.py) ---
DEJITTER_HULL_S = 2e-4  # hull line vs true capture + min latency; 600 frames, Pareto jitter
DEJITTER_Z_MAX = 4.0  # |period error| / reported σ
TEMPORAL_OFFSET_S = 1e-3  # target: offset error, 25 Hz thermal vs 30 Hz RGB, 12 s of motion
TEMPORAL_Z_MAX = 5.0  # |offset error| / reported σ
BLOB_CENTROID_PX = 0.05  # Gaussian blob centroid vs its true centre (σ 2 px, SNR 100)
LINES_ROTATION_DEG = 0.3  # target: thermal_from_depth from box-room lines (3 views)
LINES_TRANSLATION_M = 0.005  # target, same data

# --- 3D mapping (thermokit.mapping; synthetic box room of tests/mapping/_synth.py) ------------
MAP_SPLINE_POS_M = 2e-4  # spline poses at 25 Hz between 30 Hz samples of a smooth hand-held path
MAP_SPLINE_ROT_DEG = 0.02  # the same, rotation
MAP_TEMPERATURE_MEDIAN_K = 0.1  # per-vertex temperature from exact poses, smooth field
MAP_TEMPERATURE_P95_K = 0.5
MAP_ODOMETRY_ATE_M = 0.02  # 10 frames of the synthetic room (≈ 10 cm path), 320×240
MAP_TRAJECTORY_IO_M = 1e-6  # TUM trajectory written (6 decimals) and read back
MAP_REDWOOD_SAMPLE_M = 0.0025  # livingroom trajectory.log vs Open3D's 5-frame sample (2.0 mm)

# --- ground-plane calibration (tests/calib/test_ground.py; drawn survey, 320x240 thermal) ----
GROUND_LOO_MEDIAN_M = 0.1  # leave-one-out median per plane: the target
GROUND_TRUTH_M = 0.1  # true ground point's pixel mapped by the fitted homography vs surveyed
GROUND_CENTROID_PX = 0.05  # sub-pixel centroid of a blurred, anti-aliased 8 px disc
