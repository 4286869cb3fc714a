# ChArUco board, 7x5 squares of 30 mm (6x4 = 24 inner corners), 22 mm DICT_5X5_100 markers ids 0..16, OpenCV >= 4.6 layout.
name: charuco_7x5_30mm
kind: charuco
cols: 7                  # squares along x
rows: 5                  # squares along y
spacing_m: 0.030         # square size
dictionary: DICT_5X5_100 # cv2.aruco predefined dictionary
marker_m: 0.022          # marker side, including its one-bit black border
legacy_pattern: false    # true only for boards made with OpenCV < 4.6 (even row count)
