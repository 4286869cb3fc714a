# A 9x6 inner-corner chessboard of 60 mm squares (0.6 x 0.42 m printed): big enough for a fixed pair 1.1 m away (paper 003's belt cameras).
name: chessboard_9x6_60mm
kind: chessboard
cols: 9          # inner corners along x
rows: 6          # inner corners along y
spacing_m: 0.060 # square size
