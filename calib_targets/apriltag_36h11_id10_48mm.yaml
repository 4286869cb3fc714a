# One AprilTag 36h11, id 10, 48 mm black square (ViSP's hand-eye AprilTag, Franka eye-to-hand); points: its 4 outer corners, tag centre origin, x right, y down.
name: apriltag_36h11_id10_48mm
kind: apriltag
cols: 1              # one tag (kept for the common schema: must be 1)
rows: 1              # one tag (must be 1)
spacing_m: 0.048     # must equal tag_size_m (kept for the common schema)
family: 36h11        # AprilTag family: 16h5 | 25h9 | 36h10 | 36h11 (cv2.aruco DICT_APRILTAG_*)
tag_id: 10           # the id of the one tag to find
tag_size_m: 0.048    # side of the black square (outer edge of the black border), no quiet zone
