# OpenCV's sample chessboard (samples/data left01.jpg..right14.jpg): 10x7 squares of 25 mm, 9x6 inner corners.
name: chessboard_9x6_25mm
kind: chessboard
cols: 9          # inner corners along x
rows: 6          # inner corners along y
spacing_m: 0.025 # square size
