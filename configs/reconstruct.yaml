# mricath reconstruct on the committed sample experiment (sample_data/, made by `make sample-data`).
catheter: catheter.yaml
camera:
  focal_mm: 300.0          # nominal lens; the principal point is fixed at the image centre
  pixel_mm: 0.005
  estimate_focal: false
calibration:
  images: ../sample_data/calib/board_*.png
  board: {nx: 8, ny: 5, square_mm: 4.5, margin_mm: 3.0}
registration:
  image: ../sample_data/calib/registration.png
  board_in_catheter:        # from the drawing of the fixture on the base mount
    x_axis: [-1.0, 1.0, 0.0]
    y_axis: [0.0, 0.0, 1.0]
    origin_mm: [2.0, 11.0, 31.0]
  reference_frame: 0
frames:
  images: ../sample_data/frames/frame_*.png
  currents_csv: ../sample_data/currents.csv
truth: ../sample_data/truth.h5
