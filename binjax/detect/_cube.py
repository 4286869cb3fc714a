"""The circle cube (Faibish et al.'s 3-D target): white circles on the black faces of a cube.

``cube_points(gray, target)`` finds each visible face's ``cols x rows`` grid of white circles
and numbers them as ``target.points`` (face by face in ``target.faces`` order, row-major):

1. Blobs: ``cv2.SimpleBlobDetector`` (light blobs, multi-threshold) gives candidates; each is
   re-measured in a window: local black (median of the ring round it) and white (a plane
   fitted to its core: the light falls off across the image, and a tilted white level would
   pull the centroid ~0.02 px) levels, the connected region above their mean, grown by
   ``_RING_PX`` px (the blur), and the grey-level moments of ``(I - black) / (white - black)``
   there: centroid and second moments (px).
2. Grids: a face's circles form a projected planar lattice. From a blob and two of its
   nearest neighbours (a lattice basis guess) the lattice is grown by homography prediction:
   each predicted cell takes the nearest free blob within ``_GROW_TOL`` of the local spacing,
   the extents held within ``cols x rows``. A complete ``cols x rows`` lattice whose
   homography fits every centre within ``_FIT_TOL`` of the spacing is a face; its blobs are
   taken out and the next face is sought (at most ``len(target.faces)``).
3. Numbering: a face seen from outside reads like a planar target (grid x right, grid y down:
   ``CUBE_FACES``' u x v is the inward normal), so a grid numbered mirror-wise has its rows
   reversed; that leaves its 180-degree turn (and for square grids the 90-degree turns).
   Which face a grid is and which turn: every combination is scored by how well the faces
   agree on the cube corners they share (each face's homography carries its four cube
   corners into the image; the origin corner is shared by all three faces of the shipped
   target, each pair of them shares one more), and the best is kept if it is clearly best.
   The shipped layout is symmetric under the cube's 3-fold turn about its diagonal
   (x -> y -> z maps face -z onto -x onto -y, axes included), so three readings fit equally
   well there; binjax keeps the one that puts the cube's z axis within ``_UP_DEG`` of image
   up, as in the views ``binjax.synth`` renders (along the diagonal, rolled <= 12 deg). The
   other readings are the same camera with the pose turned by 120 deg: intrinsics agree.
4. Centres: a circle's image is an ellipse whose centroid is not the image of the circle's
   centre (perspective bias, up to ~0.2 px here). The image of the centre is the pole of the
   face's vanishing line (from its homography) with respect to the ellipse (from the blob's
   moments): ``c = m - 4 S n / (n . m + d)`` for the vanishing line ``n . x + d = 0``,
   centroid ``m`` and second-moment matrix ``S`` (a uniform ellipse ``(x - m)^T S^-1 (x - m)
   = 4``). Lens distortion is taken as locally affine over one circle.

Assumptions: the circles are lighter than the faces and about 4 px or more across; the
camera sees the faces from outside the cube (the shipped target: from the ``(-, -, -)``
octant, the origin corner in view) with the cube's z axis up in the image (within 60 deg); a
face counts only when all its circles are found, none at the image border; at least two
faces, sharing a cube corner, are needed to tell the faces apart.
"""

import itertools

import cv2
import numpy as np

from ..targets import CUBE_FACES, Target

_RING_PX = 3  # the measuring region: the blob's half-level region grown by this (blur 0.6 px)
_GROW_TOL = 0.3  # a blob joins a lattice cell within this fraction of the local spacing
_FIT_TOL = 0.15  # a face's homography fits every centre within this fraction of the spacing
_NEIGHBOURS = 6  # lattice basis guesses from pairs of a blob's nearest neighbours
_CORNER_TOL = 0.35  # the chosen faces agree on shared corners within this fraction ...
_CORNER_RATIO = 2.0  # ... and the next best combination is worse by at least this factor
_MIN_AREA_PX = 12.0
# Readings that the target's symmetry leaves equally good: the one whose cube z axis (from the
# origin corner along the edge of faces -x and -y) is within this of image up is kept.
_UP_DEG = 60.0


def _blob_detector(gray: np.ndarray, n_circles: int) -> cv2.SimpleBlobDetector:
    p = cv2.SimpleBlobDetector_Params()
    p.blobColor = 255
    p.minThreshold, p.maxThreshold, p.thresholdStep = 20, 240, 10
    p.filterByArea = True
    p.minArea = _MIN_AREA_PX
    p.maxArea = max(5000.0, 0.5 * gray.size / max(n_circles, 1))
    p.filterByCircularity = False
    p.filterByInertia = True
    p.minInertiaRatio = 0.05  # strongly foreshortened circles
    p.filterByConvexity = True
    p.minConvexity = 0.8
    p.minDistBetweenBlobs = 2.0
    return cv2.SimpleBlobDetector_create(p)


def _plane(dx: np.ndarray, dy: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Least-squares plane v ~ a + b dx + c dy: (a, b, c)."""
    return np.linalg.lstsq(np.c_[np.ones_like(dx), dx, dy], v, rcond=None)[0]


def _measure(img: np.ndarray, x: float, y: float, size: float):
    """Centroid (2,) and second moments (2, 2) px of the light blob near (x, y), or None."""
    h, w = img.shape
    R = int(np.ceil(size + 2 * _RING_PX + 4))
    xi, yi = int(round(x)), int(round(y))
    x0, x1, y0, y1 = xi - R, xi + R + 1, yi - R, yi + R + 1
    if x0 < 0 or y0 < 0 or x1 > w or y1 > h:
        return None  # too close to the image border to measure
    win = img[y0:y1, x0:x1]
    yy, xx = np.mgrid[y0:y1, x0:x1]
    inner = (xx - x) ** 2 + (yy - y) ** 2 <= max(1.0, (0.25 * size) ** 2)
    hi = float(np.median(win[inner]))
    lo = float(np.percentile(win, 20))
    if hi - lo < 10:
        return None
    for _ in range(2):  # threshold at mid level, then re-read black from the blob's own ring
        n, lab = cv2.connectedComponents((win > (lo + hi) / 2).astype(np.uint8), connectivity=4)
        c = lab[yi - y0, xi - x0]
        if c == 0:
            return None
        mask = (lab == c).astype(np.uint8)
        if mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any():
            return None  # not a closed blob within the window
        k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * _RING_PX + 1,) * 2)
        region = cv2.dilate(mask, k).astype(bool)
        ring = cv2.dilate(mask, k, iterations=2).astype(bool) & ~region
        lo = float(np.median(win[ring]))
        core = cv2.erode(mask, np.ones((3, 3), np.uint8)).astype(bool)
        if core.sum() >= 3:
            hi = float(np.median(win[core]))
        if hi - lo < 10:
            return None
    # The light falls off across the image: white and black as planes over the blob (white
    # from its core, black from its ring), else the brighter side pulls the centroid.
    hi_plane = _plane(xx[core] - x, yy[core] - y, win[core]) if core.sum() >= 12 else (hi, 0, 0)
    lo_plane = (lo, 0.0, 0.0)
    dx, dy = xx[region] - x, yy[region] - y
    hi_xy = hi_plane[0] + hi_plane[1] * dx + hi_plane[2] * dy
    lo_xy = lo_plane[0] + lo_plane[1] * dx + lo_plane[2] * dy
    if np.any(hi_xy - lo_xy < 10):
        return None
    wgt = (win[region] - lo_xy) / (hi_xy - lo_xy)
    sw = wgt.sum()
    if sw <= 0:
        return None
    px, py = xx[region], yy[region]
    m = np.array([(wgt * px).sum(), (wgt * py).sum()]) / sw
    dx, dy = px - m[0], py - m[1]
    S = np.array([[(wgt * dx * dx).sum(), (wgt * dx * dy).sum()],
                  [(wgt * dx * dy).sum(), (wgt * dy * dy).sum()]]) / sw  # fmt: skip
    if np.linalg.det(S) <= 0:
        return None
    return m, S


def _blobs(gray: np.ndarray, n_circles: int) -> tuple[np.ndarray, np.ndarray]:
    """(centroids (M, 2), second moments (M, 2, 2)) of the light blobs, px."""
    img = gray.astype(np.float64)
    kps = _blob_detector(gray, n_circles).detect(gray)
    ms, Ss = [], []
    for kp in kps:
        r = _measure(img, kp.pt[0], kp.pt[1], kp.size)
        if r is None:
            continue
        m, S = r
        if ms and np.min(np.linalg.norm(np.array(ms) - m, axis=1)) < 1.0:
            continue  # the same blob twice
        ms.append(m)
        Ss.append(S)
    return np.array(ms).reshape(-1, 2), np.array(Ss).reshape(-1, 2, 2)


def _homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """3x3 map of lattice points src (n, 2) onto pixels dst (n, 2): affine for n = 3."""
    src, dst = src.astype(np.float64), dst.astype(np.float64)
    if len(src) == 3:
        return np.vstack([cv2.getAffineTransform(src.astype(np.float32), dst.astype(np.float32)),
                          [0.0, 0.0, 1.0]])  # fmt: skip
    H, _ = cv2.findHomography(src, dst, 0)
    return H


def _apply(H: np.ndarray, p: np.ndarray) -> np.ndarray:
    x = np.c_[p, np.ones(len(p))] @ H.T
    return x[:, :2] / x[:, 2:]


def _extents_ok(ms, ns, cols: int, rows: int) -> bool:
    e = sorted((max(ms) - min(ms) + 1, max(ns) - min(ns) + 1))
    return e[0] <= min(cols, rows) and e[1] <= max(cols, rows)


def _grow(P: np.ndarray, free: np.ndarray, seed: tuple, cols: int, rows: int):
    """Grow a lattice from blobs seed = (origin, +m neighbour, +n neighbour): cell -> blob."""
    i, j, k = seed
    cells = {(0, 0): i, (1, 0): j, (0, 1): k}
    taken = set(seed)
    for _ in range(4 * (cols + rows)):
        keys = list(cells)
        H = _homography(np.array(keys, float), P[[cells[c] for c in keys]])
        if H is None:
            return cells
        ms, ns = [c[0] for c in keys], [c[1] for c in keys]
        cand = [
            (m, n)
            for m in range(min(ms) - 1, max(ms) + 2)
            for n in range(min(ns) - 1, max(ns) + 2)
            if (m, n) not in cells and _extents_ok(ms + [m], ns + [n], cols, rows)
        ]
        if not cand:
            return cells
        c = np.array(cand, float)
        pred = _apply(H, c)
        step = np.minimum(
            np.linalg.norm(_apply(H, c + [1, 0]) - pred, axis=1),
            np.linalg.norm(_apply(H, c + [0, 1]) - pred, axis=1),
        )
        idx = np.flatnonzero(free)
        idx = np.array([b for b in idx if b not in taken], dtype=np.intp)
        if len(idx) == 0:
            return cells
        d = np.linalg.norm(pred[:, None] - P[idx][None], axis=-1)
        best = d.argmin(axis=1)
        added = False
        for t in np.argsort(d[np.arange(len(cand)), best]):
            b = int(idx[best[t]])
            if d[t, best[t]] > _GROW_TOL * step[t] or b in taken:
                continue
            m, n = cand[t]
            ms_all, ns_all = [q[0] for q in cells], [q[1] for q in cells]
            if not _extents_ok(ms_all + [m], ns_all + [n], cols, rows):
                continue
            cells[(m, n)] = b
            taken.add(b)
            added = True
        if not added:
            return cells
    return cells


def _signed_area(q: np.ndarray) -> float:
    return float(np.sum(q[:, 0] * np.roll(q[:, 1], -1) - np.roll(q[:, 0], -1) * q[:, 1]))


def _as_grid(cells: dict, P: np.ndarray, cols: int, rows: int) -> np.ndarray | None:
    """(rows, cols) blob indices, grid x along the columns, not mirrored; None if incomplete."""
    if len(cells) != cols * rows:
        return None
    ms, ns = [c[0] for c in cells], [c[1] for c in cells]
    em, en = max(ms) - min(ms) + 1, max(ns) - min(ns) + 1
    G = np.full((rows, cols), -1, dtype=np.intp)
    for (m, n), b in cells.items():
        if (em, en) == (cols, rows):
            G[n - min(ns), m - min(ms)] = b
        elif (em, en) == (rows, cols):
            G[m - min(ms), n - min(ns)] = b
        else:
            return None
    if (G < 0).any():
        return None
    corners = P[[G[0, 0], G[0, -1], G[-1, -1], G[-1, 0]]]
    return G[::-1] if _signed_area(corners) < 0 else G


def _lattice_xy(cols: int, rows: int) -> np.ndarray:
    """(rows * cols, 2) lattice coordinates (column, row), row-major."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    return np.c_[c.ravel(), r.ravel()].astype(np.float64)


def _find_grids(P: np.ndarray, cols: int, rows: int, max_grids: int) -> list[np.ndarray]:
    """Up to max_grids complete (rows, cols) grids of blob indices, best fitting first."""
    free = np.ones(len(P), dtype=bool)
    grids = []
    lat = _lattice_xy(cols, rows)
    while len(grids) < max_grids and free.sum() >= cols * rows:
        found = None
        idx = np.flatnonzero(free)
        for i in idx:
            d = np.linalg.norm(P[idx] - P[i], axis=1)
            near = idx[np.argsort(d)[1 : _NEIGHBOURS + 1]]
            for j, k in itertools.permutations(near, 2):
                a, b = P[j] - P[i], P[k] - P[i]
                cross = a[0] * b[1] - a[1] * b[0]
                if abs(cross) < 0.3 * np.linalg.norm(a) * np.linalg.norm(b) or cross < 0:
                    continue  # nearly parallel; each unordered pair once (one handedness)
                G = _as_grid(_grow(P, free, (i, j, k), cols, rows), P, cols, rows)
                if G is None:
                    continue
                q = P[G.ravel()]
                H = _homography(lat, q)
                spacing = np.median(np.linalg.norm(np.diff(q.reshape(rows, cols, 2), axis=1),
                                                   axis=-1))  # fmt: skip
                if np.linalg.norm(_apply(H, lat) - q, axis=1).max() <= _FIT_TOL * spacing:
                    found = G
                    break
            if found is not None:
                break
        if found is None:
            break
        grids.append(found)
        free[found.ravel()] = False
    return grids


def _turns(G: np.ndarray) -> list[np.ndarray]:
    """A grid's readings that keep its handedness: itself and its 180-degree turn (square
    grids also the 90-degree turns), each as G_t[row, col] = blob of target cell (row, col)."""
    out = [G, G[::-1, ::-1]]
    if G.shape[0] == G.shape[1]:
        out += [np.rot90(G, 1), np.rot90(G, -1)]
    return out


def _face_corners(t: Target, face: str) -> tuple[np.ndarray, np.ndarray]:
    """A face's 4 cube corners: (4, 3) m in the cube frame and (4, 2) lattice (col, row)."""
    o, u, v = (np.asarray(a, dtype=np.float64) for a in CUBE_FACES[face])
    L, s = t.size_m, t.spacing_m
    a0, b0 = t.face_offset_m()
    ab = np.array([[0.0, 0.0], [L, 0.0], [L, L], [0.0, L]])
    X = o * L + ab[:, :1] * u + ab[:, 1:] * v
    return X, (ab - [a0, b0]) / s


def _identify(t: Target, P: np.ndarray, grids: list[np.ndarray]):
    """Which face each grid is, and its turn: (faces, turned grids, rms, next rms) or a reason."""
    cols, rows = t.cols, t.rows
    lat = _lattice_xy(cols, rows)
    corners = {f: _face_corners(t, f) for f in t.faces}
    # per grid and turn: the homography target lattice -> image
    Hs = [[_homography(lat, P[Gt.ravel()]) for Gt in _turns(G)] for G in grids]
    scored = []
    for faces in itertools.permutations(t.faces, len(grids)):
        for turn in itertools.product(*(range(len(h)) for h in Hs)):
            seen: dict[tuple, list] = {}
            for g, (f, k) in enumerate(zip(faces, turn, strict=True)):
                X, ab = corners[f]
                for key, p in zip(map(tuple, np.round(X, 9)), _apply(Hs[g][k], ab), strict=True):
                    seen.setdefault(key, []).append(p)
            terms = [np.sum((np.array(v) - np.mean(v, axis=0)) ** 2) for v in seen.values()
                     if len(v) > 1]  # fmt: skip
            n = sum(len(v) - 1 for v in seen.values() if len(v) > 1)
            if n:
                scored.append((float(np.sqrt(sum(terms) / n)), faces, turn))
    if not scored:
        return None, "they share no cube corner, so they cannot be told apart"
    scored.sort(key=lambda s: s[0])
    best = scored[0][0]
    ties = [s for s in scored if s[0] < _CORNER_RATIO * max(best, 1e-3)]
    rest = [s[0] for s in scored if s[0] >= _CORNER_RATIO * max(best, 1e-3)]
    if len(ties) > 1:
        # The shipped layout is symmetric under the cube's 3-fold turn about its diagonal
        # (x -> y -> z): the readings related by it fit equally well. Keep the one whose
        # cube z axis points up in the image (the views binjax.synth renders: see _UP_DEG).
        up = [(_up_angle_deg(t, corners, Hs, s[1], s[2]), s) for s in ties]
        up.sort(key=lambda a: a[0])
        if up[0][0] > _UP_DEG or (len(up) > 1 and up[1][0] <= _UP_DEG):
            angles = ", ".join(f"{a:.0f}" for a, _ in up)
            return None, (
                f"{len(ties)} readings of them fit equally well (the target is symmetric)"
                f" and none puts the cube's z axis clearly up in the image (they put it"
                f" {angles} deg from up; binjax takes the one within {_UP_DEG:g} deg); turn"
                " the camera (or the cube) so that the cube's z edge points up"
            )
        ties = [up[0][1]]
    rms, faces, turn = ties[0]
    nxt = min(rest) if rest else np.inf
    turned = [_turns(G)[k] for G, k in zip(grids, turn, strict=True)]
    return (faces, turned, rms, nxt), None


def _up_angle_deg(t: Target, corners: dict, Hs: list, faces: tuple, turn: tuple) -> float:
    """Angle (deg) between image up and the image of the cube's z axis (origin corner to
    (0, 0, size_m)) under one reading; inf when its faces do not carry both corners."""
    ends = [np.zeros(3), np.array([0.0, 0.0, t.size_m])]
    img = [[], []]
    for g, (f, k) in enumerate(zip(faces, turn, strict=True)):
        X, ab = corners[f]
        q = _apply(Hs[g][k], ab)
        for e, end in enumerate(ends):
            hit = np.flatnonzero(np.linalg.norm(X - end, axis=1) < 1e-9)
            img[e] += [q[h] for h in hit]
    if not img[0] or not img[1]:
        return np.inf
    d = np.mean(img[1], axis=0) - np.mean(img[0], axis=0)
    return float(np.degrees(np.arccos(np.clip(-d[1] / max(np.linalg.norm(d), 1e-12), -1, 1))))


def _pole_centres(P: np.ndarray, S: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Images of the circle centres (n, 2) px: the pole of the face's vanishing line
    ``H^-T (0, 0, 1)`` with respect to each blob's ellipse (centroid P, second moments S)."""
    line = np.linalg.solve(H.T, np.array([0.0, 0.0, 1.0]))
    n, d = line[:2], line[2]
    return P - 4.0 * np.einsum("kij,j->ki", S, n) / (P @ n + d)[:, None]


def cube_points(gray: np.ndarray, t: Target):
    """Find a circle_cube's circles in a (H, W) uint8 image.

    Returns ``((q (n, 2) px, ids (n,), attempt), None)`` when at least two faces are found
    and told apart, else ``(None, reason)``. ``attempt`` names the faces found and, when some
    are missing, says so: ``"blobs+lattice faces -z -x -y"``,
    ``"blobs+lattice faces -z -x (-y not found)"``.
    """
    cols, rows = t.cols, t.rows
    per_face = cols * rows
    P, S = _blobs(gray, len(t.points))
    grids = _find_grids(P, cols, rows, len(t.faces))
    if not grids:
        return None, (
            f"no face of {t.name} found (no {cols}x{rows} grid of light circles among"
            f" {len(P)} blobs); show the camera two or three faces of the cube, its origin"
            " corner in view"
        )
    if len(grids) < 2:
        return None, (
            f"only one face of {t.name} found (a {cols}x{rows} grid; {len(P)} blobs): one face"
            " cannot tell which face it is nor which way up; show the camera two or three"
            " faces of the cube, its origin corner in view"
        )
    found, reason = _identify(t, P, grids)
    if found is None:
        return None, f"{t.name}: {len(grids)} faces found but {reason}"
    faces, turned, rms, nxt = found
    spacing = float(np.median([np.linalg.norm(np.diff(P[G], axis=1), axis=-1).mean()
                               for G in turned]))  # fmt: skip
    if rms > _CORNER_TOL * spacing or nxt < _CORNER_RATIO * rms:
        return None, (
            f"{t.name}: {len(grids)} faces found but not told apart (their shared cube"
            f" corners agree to {rms:.1f} px, the next best reading to {nxt:.1f} px, grid"
            f" spacing {spacing:.1f} px); show the camera the cube's origin corner and its"
            " three faces"
        )
    lat = _lattice_xy(cols, rows)
    qs, ids = [], []
    for f, G in zip(faces, turned, strict=True):
        b = G.ravel()
        H = _homography(lat, P[b])
        qs.append(_pole_centres(P[b], S[b], H))
        ids.append(t.faces.index(f) * per_face + np.arange(per_face))
    order = np.argsort(np.concatenate(ids), kind="stable")
    q, ids = np.concatenate(qs)[order], np.concatenate(ids)[order]
    names = sorted(faces, key=t.faces.index)
    attempt = "blobs+lattice faces " + " ".join(names)
    missing = [f for f in t.faces if f not in faces]
    if missing:
        attempt += f" ({' '.join(missing)} not found)"
    return (q, ids, attempt), None
