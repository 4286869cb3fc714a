# Symmetric circle grid: 7x6 black circles of 15 mm diameter on white, centres 30 mm apart (cv2.findCirclesGrid SYMMETRIC_GRID).
name: circles_7x6_30mm
kind: circles
cols: 7                  # circles along x
rows: 6                  # circles along y
spacing_m: 0.030         # centre-to-centre spacing
circle_diameter_m: 0.015
