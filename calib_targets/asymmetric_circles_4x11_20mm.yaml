# OpenCV's asymmetric circle grid (acircles_pattern.png): 4 circles per row, 11 rows, unit s = 20 mm, 10 mm black circles on white.
name: asymmetric_circles_4x11_20mm
kind: asymmetric_circles
cols: 4                  # circles per row
rows: 11                 # rows
spacing_m: 0.020         # OpenCV's unit s: object point ((2*j + i % 2) * s, i * s, 0) for row i, column j,
                         # so circles in a row are 2 s = 40 mm apart and neighbouring rows s = 20 mm apart
circle_diameter_m: 0.010
