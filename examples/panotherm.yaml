# PanoTherm run configuration (thermokit.apps.panotherm.load_config).
# Relative paths are resolved against this file's folder. Every key is checked: a typo is an
# error naming the closest valid key. Units: metres, seconds, Hz; no angles here.
schema_version: 1

# Exactly one source kind: recording | uvc | flirpy | simulator.
sources:
  recording:
    folder: panotherm_sim          # a recording folder, e.g. `thermokit.sim.simulate("blindspot", ...)`
    realtime: false                # true: replay at the recorded timestamps (speed x)
    speed: 1.0
    # cameras: [cam0, cam1, cam2, cam3]   # default: every camera of the recording
  # uvc:
  #   resolution_wh: [320, 240]
  #   fps: 27
  #   devices: {cam0: /dev/video0, cam1: /dev/video2, cam2: /dev/video4, cam3: /dev/video6}
  #   radiometry: lepton_tlinear   # counts -> °C: lepton_tlinear (default; FLIR Lepton TLinear,
  #                                # 0.01 K per count, or {lepton_tlinear: {resolution_k: 0.1}}),
  #                                # {linear: {gain_c_per_count: 0.04, offset_c: -273.15}}, none
  # flirpy:
  #   model: lepton                # lepton | boson  (pip install flirpy)
  #   devices: {cam0: 0, cam1: 1, cam2: 2, cam3: 3}
  #   radiometry: lepton_tlinear   # as for uvc
  # simulator:                    # the simulated rig, rendered live (thermokit.sim)
  #   scenario: blindspot          # blindspot | parking | calibration
  #   seed: 0
  #   duration_s: 20
  #   realtime: false

# thermokit rig file (thermokit.camera.load) and rig placement on the car (vehicle_from_rig).
# A simulated recording carries its true ones in groundtruth/; use your calibration otherwise.
rig: panotherm_sim/groundtruth/rig.yaml
registration: panotherm_sim/groundtruth/registration.yaml

sync:
  rate_hz: 27.0                    # frame sets per second
  # tolerance_s: 0.0222            # offline matching window; default 0.6 of a period (half a
                                   # period drops cameras whose phase sits at the boundary)
  stale_periods: 5                 # a camera silent this many periods is stale (slot None)

panorama:
  # width: 776                     # pixels for 360°; default: the rig's own resolution (776 for
                                   # four 320 px, 105° cameras, as `thermokit demo`). 1440 looks
                                   # smoother but costs ~2x per frame set.
  # rows: 188                      # default: the rows the cameras see at that width
  projection_radius_m: 5.0         # cylinder radius the images are projected on (default 5 m:
                                   # people 2-15 m from the car are stitched with least parallax)
  # seam_profile: false            # true: overlap columns where a tracked person stands are
                                   # stitched at their distance (~2x stitch time while they do)

# ego_motion: auto                 # the vehicle's turns move the tracks: auto = the recording's
                                   # vehicle.csv yaw rate, else the panorama's own shift;
                                   # vehicle | panorama | off

detector:
  kind: hotspot                    # hotspot | onnx
  params:
    window_c: [24.0, 40.0]         # plausible apparent temperature of people, °C
    delta_c: 3.0
    blob: {min_area_px: 20, min_height_px: 6}
  # kind: onnx
  # params: {model_path: models/yolov8n-thermal.onnx, conf_threshold: 0.3}

tracker:
  kind: bytetrack                  # bytetrack (panorama boxes, wraps at the seam) | ground
  params:
    track_thresh: 0.5
    track_buffer: 30
    frame_rate: 27.0

# 'default' = left/right blind spots, front and rear of the simulated car (4.5 m x 1.8 m).
# Or {default: {car_length_m: 4.9, car_width_m: 1.9, side_width_m: 3.5}}, or a list:
#   - {name: kerb, polygon_xy_m: [[-3, -0.9], [2, -0.9], [2, -2.5], [-3, -2.5]]}
zones: default

outputs:
  folder: panotherm_out
  tracks_csv: true                 # true = default file name, or a file name, or false
  tracks_jsonl: false
  mot: tracks_mot.txt              # MOTChallenge text file
  panorama_mp4: true
  radar_mp4: true
  rerun: false                     # true needs: pip install "thermokit[viz]"
