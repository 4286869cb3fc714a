# Faibish's 3-D target: a 50 cm Plexiglas cube with 45 white circles on black, here 15 (5x3) on each of three faces.
#
# The paper gives only "50 cm cube, 45 white circles on black"; binjax's layout (an assumption):
# - Cube frame: the cube fills [0, size_m]^3; the three patterned faces are the ones that meet
#   at the origin corner, so a camera looking at that corner sees all 45 circles.
# - Each face is black with a 5 (cols) x 3 (rows) grid of white circles, centres spacing_m apart,
#   centred on the face: first centre at ((size_m - 4 spacing_m) / 2, (size_m - 2 spacing_m) / 2)
#   = (0.05, 0.15) m from the face origin, along the face's (u, v) axes:
#     "-z" (plane z = 0): origin (0, 0, 0), u = +x, v = +y
#     "-x" (plane x = 0): origin (0, 0, 0), u = +y, v = +z
#     "-y" (plane y = 0): origin (0, 0, 0), u = +z, v = +x
#   (u x v is the inward normal, so seen from outside each face reads like a planar target,
#   grid x to the right and grid y down.)
# - Points: face by face in `faces` order, row-major within a face (x fastest): 45 points.
# - Symmetry: turning the cube 120 deg about its diagonal maps -z -> -x -> -y (grid axes
#   included), so an image alone fits three labellings equally well; binjax.detect keeps the one
#   that puts the cube's z edge within 60 deg of "up" in the image (true for every view
#   binjax.synth renders). A real cube should make one face different (a missing circle).
name: circle_cube_500mm
kind: circle_cube
cols: 5                  # circles along each face's u (x)
rows: 3                  # circles along each face's v (y)
spacing_m: 0.100         # centre-to-centre spacing on a face
circle_diameter_m: 0.060
size_m: 0.500            # cube edge
faces: ["-z", "-x", "-y"]
