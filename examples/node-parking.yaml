# The parking-lot node (issue #19): thermal + 1 MP HDR + 6 MP colour on a mast.
# thermokit node replay R --config examples/node-parking.yaml --out DIR
# Layout and every option: docs/node.md. Relative paths are relative to the recording.
node:
  id: parking-01
site:
  anchor: recording            # metadata.site_anchor of the recording (ENU at it = site frame)
ground:
  survey: survey               # calibrate the ground planes from <recording>/survey/
cameras:
  thermal:
    chain:
      - undistort
      - stabilize: {mode: homography}
      - foreground: {method: gaussian, k_sigma: 4.0, min_delta: 1.5}
      - blobs: {min_area_px: 25, merge_gap_px: 6}
      - refpoint
      - ground: {sigma_px: 0.7}
      - temperature
      - wgs84
  hdr:
    max_width_px: 640          # 1280x800 processed at 640x400
    chain:
      - undistort
      - stabilize: {mode: homography}
      - foreground: {method: gaussian, k_sigma: 4.0, min_delta: 10.0, shadows: true}
      - blobs: {min_area_px: 200, close_px: 15, merge_gap_px: 16}
      - refpoint
      - ground: {sigma_px: 3.0}      # shadows and low contrast: thermal leads for people
      - wgs84
  color:
    max_width_px: 768          # 6 MP processed at 768x512 (TCA undone in the same remap)
    chain:
      - undistort
      - stabilize: {mode: homography}
      - foreground: {method: gaussian, k_sigma: 4.0, min_delta: 12.0, shadows: true}
      - blobs: {min_area_px: 1200, close_px: 36, merge_gap_px: 40}
      - refpoint
      - ground: {sigma_px: 6.0}
      - wgs84
fusion:
  gate_m: 3.0
  max_misses: 10               # coast 1 s at 10 Hz before a track ends
rules:
  # the parking rule set: arrive / leave per zone (site metres, = groundtruth/zones.yaml)
  zones:
    - name: lot
      polygon: [[10.0, -8.0], [34.0, -8.0], [34.0, 8.0], [10.0, 8.0]]
    - name: pavement
      polygon: [[8.0, -11.0], [42.0, -11.0], [42.0, -8.0], [8.0, -8.0]]
  enter_frames: 3
  leave_frames: 3
  startup_s: 1.0               # objects first reported in the first second were there at start
  host_classes: [car]          # people appear / vanish only at cars (getting out / in)
  host_gate_m: 3.5
  min_age_s: 1.0               # tracks younger than this make no events (yet)
  # dwell_s: 60                # a dwell event per stay longer than this
  # count_threshold: 10        # the lot is full / has room again
  # positions:                 # "object at GPS position"
  #   - {name: gate, lat_deg: 48.1, lon_deg: 11.5, radius_m: 3.0}
output:
  thumbnails: false            # anonymised by design: no pixels leave the node
  thumbnail_px: 32
