# ViSP's hand-eye chessboard (apps/calibration/hand-eye, Franka eye-in-hand): 10x7 squares of 23.6 mm, 9x6 inner corners.
name: chessboard_9x6_23.6mm
kind: chessboard
cols: 9           # inner corners along x
rows: 6           # inner corners along y
spacing_m: 0.0236 # square size
