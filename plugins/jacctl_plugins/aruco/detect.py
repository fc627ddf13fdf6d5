"""Marker detection, the paper frame and the pen-marker pose.

* :class:`Layout`: what is printed where: the dictionary, the three desk markers'
  corners in the paper frame, the pen marker's id and size and the marker-to-tip
  offset (in the marker frame). From a simulated scene's geometry
  (:func:`jacctl_hands.markers.geometry`) or the printed page's parameters
  (:func:`Layout.printed`).
* :class:`MarkerDetector`: ``cv2.aruco.ArucoDetector`` without refinement on the full
  frame, then AprilTag corner refinement on a crop (~150 px) around each marker found
  (the refinement costs ~150 ms on a full 720p frame, a few ms on crops).
* :class:`PaperFrame`: the camera-to-paper transform from the desk markers' corners,
  averaged over the first frames, then frozen (the pen hides desk markers at times).
* :func:`marker_pose_candidates` / :func:`choose_pose`: both ``SOLVEPNP_IPPE_SQUARE``
  solutions of the pen marker and the choice between them by a prior on the marker's
  normal (the previous pose's, else the expected one), never by reprojection error,
  which flips between the two on small markers. :func:`reprojection_rms`: how well the
  chosen pose explains the corners (the sensor refuses a pose that explains them many
  times worse than usual).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

REFINE = {
    "apriltag": cv2.aruco.CORNER_REFINE_APRILTAG,
    "subpix": cv2.aruco.CORNER_REFINE_SUBPIX,
    "contour": cv2.aruco.CORNER_REFINE_CONTOUR,
    "none": cv2.aruco.CORNER_REFINE_NONE,
    "edges": cv2.aruco.CORNER_REFINE_NONE,  # refine_edges below: line fits to the 4 edges
}


def square_points(size: float) -> np.ndarray:
    """Marker-frame corners TL, TR, BR, BL of a square marker of side ``size`` (m)."""
    h = size / 2
    return np.array([[-h, h, 0], [h, h, 0], [h, -h, 0], [-h, -h, 0]], float)


def dictionary(name: str):
    try:
        return cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, name))
    except AttributeError:
        raise ValueError(f"unknown ArUco dictionary {name!r}") from None


@dataclass
class Layout:
    """Marker ids, sizes and where they are (paper frame, m)."""

    dictionary: str
    desk: dict[int, np.ndarray]  # id -> (4, 3) corners TL, TR, BR, BL in the paper frame
    pen_id: int
    pen_size: float
    tip_offset: np.ndarray  # tip in the pen-marker frame (m)
    paper_normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    #: expected pen-marker normal in the paper frame (the IPPE prior before any pose)
    pen_normal: np.ndarray | None = None

    @classmethod
    def from_geometry(cls, g: dict) -> Layout:
        """From the dict :func:`jacctl_hands.markers.add_markers` returns / stores."""
        return cls(
            dictionary=g["dictionary"],
            desk={int(m["id"]): np.asarray(m["corners"], float) for m in g["desk"]},
            pen_id=int(g["pen"]["id"]), pen_size=float(g["pen"]["size"]),
            tip_offset=np.asarray(g["pen"]["tip_offset"], float),
            paper_normal=np.asarray(g.get("paper_normal", [0, 0, 1]), float),
            pen_normal=(np.asarray(g["pen"]["normal"], float) if "normal" in g["pen"] else None),
        )

    @classmethod
    def printed(cls, dictionary: str = "DICT_4X4_50", desk_ids=(0, 1, 2), pen_id: int = 10,
                desk_size: float = 0.04, spacing: float = 0.12, pen_size: float = 0.03,
                tip_offset=(0.0, 0.0, -0.14)) -> Layout:
        """The page ``jacctl markers`` prints: origin marker centre = paper origin, the
        second marker ``spacing`` along +x, the third along +y, all facing up (+z)."""
        desk = {}
        for mid, (ox, oy) in zip(desk_ids, [(0, 0), (1, 0), (0, 1)]):
            desk[int(mid)] = square_points(desk_size) + [ox * spacing, oy * spacing, 0.0]
        return cls(dictionary, desk, int(pen_id), float(pen_size), np.asarray(tip_offset, float))

    @property
    def ids(self) -> list[int]:
        return [*self.desk, self.pen_id]


class MarkerDetector:
    """Unrefined detection on the full frame, AprilTag (or other) refinement on crops."""

    def __init__(self, dictionary_name: str = "DICT_4X4_50", refine: str = "edges",
                 crop: int = 150, ids: list[int] | None = None, downscale: int = 0):
        d = dictionary(dictionary_name)
        coarse = cv2.aruco.DetectorParameters()
        coarse.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_NONE
        self.coarse = cv2.aruco.ArucoDetector(d, coarse)
        self.refine = refine
        fine = cv2.aruco.DetectorParameters()
        fine.cornerRefinementMethod = REFINE[refine]
        if refine == "subpix":
            fine.cornerRefinementWinSize = 3
            fine.relativeCornerRefinmentWinSize = 0.3  # (sic) caps the window otherwise
        self.fine = cv2.aruco.ArucoDetector(d, fine)
        self.crop, self.ids = crop, None if ids is None else set(ids)
        self.downscale = downscale  # 0 = auto: 2 for frames >= 1000 px wide

    def detect(self, image: np.ndarray) -> dict[int, np.ndarray]:
        """Marker id -> (4, 2) float corners (TL, TR, BR, BL, pixel centres at integers)."""
        gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
        H, W = gray.shape
        k = self.downscale or (2 if max(H, W) >= 1000 else 1)
        if k > 1:
            small = cv2.resize(gray, (W // k, H // k), interpolation=cv2.INTER_AREA)
            corners, ids, _ = self.coarse.detectMarkers(small)
            corners = [c * k + (k - 1) / 2 for c in corners]
        else:
            corners, ids, _ = self.coarse.detectMarkers(gray)
        out: dict[int, np.ndarray] = {}
        if ids is None:
            return out
        for c, i in zip(corners, ids.ravel()):
            i = int(i)
            if self.ids is not None and i not in self.ids:
                continue
            c = c.reshape(4, 2).astype(float)
            if i in out:  # the same id twice: keep neither (ambiguous)
                out[i] = None
                continue
            if self.refine == "edges":
                c = refine_edges(gray, c)
            elif self.refine != "none":
                c = self._refine(gray, c, i, W, H)
            out[i] = c
        return {i: c for i, c in out.items() if c is not None}

    def _refine(self, gray, c, i, W, H):
        lo, hi = c.min(0), c.max(0)
        half = max(self.crop / 2, 0.8 * float((hi - lo).max()))
        mid = (lo + hi) / 2
        x0, y0 = (int(max(0, np.floor(mid[0] - half))), int(max(0, np.floor(mid[1] - half))))
        x1, y1 = (int(min(W, np.ceil(mid[0] + half))), int(min(H, np.ceil(mid[1] + half))))
        sub = np.ascontiguousarray(gray[y0:y1, x0:x1])
        cc, ii, _ = self.fine.detectMarkers(sub)
        if ii is None:
            return c
        best, err = None, np.inf
        for c2, i2 in zip(cc, ii.ravel()):
            if int(i2) != i:
                continue
            c2 = c2.reshape(4, 2).astype(float) + [x0, y0]
            e = np.abs(c2 - c).max()
            if e < err:
                best, err = c2, e
        # a refinement that moved a corner by more than 3 px found something else
        return best if best is not None and err < 3.0 else c


def refine_edges(gray: np.ndarray, corners: np.ndarray, iterations: int = 2,
                 reach: float = 3.0, max_shift: float = 4.0) -> np.ndarray:
    """Sub-pixel corners of a square marker from straight-line fits to its four outer edges.

    Along each side (its middle 70 %) the grey profile across the edge is sampled every
    0.25 px over +-``reach`` px (bilinear). Each profile's edge is located by its area:
    with the profile normalised from the dark level (inside) to the bright one
    (outside), the edge lies ``reach - integral(p)`` in from the outer end, which is
    exact for a blurred or pixel-area-sampled step whatever its sub-pixel phase (the
    steepest-gradient point is not: it snaps towards pixel centres on edges aligned with
    the pixel grid). A line is fitted through the edge points (total least squares) and
    adjacent lines intersected; repeated ``iterations`` times from the new corners (the
    first pass may start ~2 px off). ``reach`` is capped at 40 % of a marker cell (the inner
    bits make edges one cell inside; the white margin must be wider than ``reach``).
    """
    c0 = np.asarray(corners, float).reshape(4, 2)
    side = float(np.mean(np.linalg.norm(c0 - np.roll(c0, -1, 0), axis=1)))
    reach = float(min(reach, 0.4 * side / 6))
    if reach < 1.0:
        return c0
    # work on a float crop around the marker (converting the whole frame costs ms)
    H, W = gray.shape
    lo = np.maximum(np.floor(c0.min(0) - 2 * reach - 2), 0).astype(int)
    hi = np.minimum(np.ceil(c0.max(0) + 2 * reach + 3), [W, H]).astype(int)
    g = gray[lo[1]:hi[1], lo[0]:hi[0]].astype(np.float32)
    c0 = c0 - lo
    c = c0.copy()
    step = 0.25
    offs = np.arange(-reach, reach + 1e-9, step)
    n_end = max(2, int(0.5 / step))
    S = max(6, int(side * 0.7))
    frac = np.linspace(0.15, 0.85, S)
    for _ in range(iterations):
        a, b = c, np.roll(c, -1, 0)  # the 4 sides: corner i -> corner i+1
        L = np.linalg.norm(b - a, axis=1)
        if L.min() < 4:
            return c0 + lo
        d = (b - a) / L[:, None]
        n = np.stack([d[:, 1], -d[:, 0]], 1)  # outward normals (corners run clockwise)
        base = a[:, None, :] + (frac[None, :, None] * L[:, None, None]) * d[:, None, :]
        pts = base[:, :, None, :] + offs[None, None, :, None] * n[:, None, None, :]
        prof = cv2.remap(g, pts[..., 0].reshape(4 * S, -1).astype(np.float32),
                         pts[..., 1].reshape(4 * S, -1).astype(np.float32),
                         cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        dark = prof[:, :n_end].mean(1)
        bright = prof[:, -n_end:].mean(1)
        contrast = bright - dark
        w = (contrast > max(10.0, 0.3 * float(contrast.max()))).astype(float).reshape(4, S)
        if w.sum(1).min() < 4:
            return c0 + lo
        p = (prof - dark[:, None]) / np.maximum(contrast, 1e-6)[:, None]  # no clipping
        area = (p.sum(1) - 0.5 * (p[:, 0] + p[:, -1])) * step  # trapezoid rule
        t = (reach - area).reshape(4, S)
        e = base + t[..., None] * n[:, None, :]  # (4, S, 2) edge points
        wn = w / w.sum(1, keepdims=True)
        m = (wn[..., None] * e).sum(1)  # (4, 2)
        r = e - m[:, None, :]
        cxx, cyy = (wn * r[..., 0] ** 2).sum(1), (wn * r[..., 1] ** 2).sum(1)
        cxy = (wn * r[..., 0] * r[..., 1]).sum(1)
        ang = 0.5 * np.arctan2(2 * cxy, cxx - cyy)  # direction of the line
        nn = np.stack([-np.sin(ang), np.cos(ang)], 1)  # line normals
        rho = (nn * m).sum(1)
        n1, r1 = np.roll(nn, 1, 0), np.roll(rho, 1)  # side i-1 meets side i at corner i
        det = n1[:, 0] * nn[:, 1] - n1[:, 1] * nn[:, 0]
        if np.abs(det).min() < 1e-6:
            return c0 + lo
        out = np.stack([(r1 * nn[:, 1] - rho * n1[:, 1]) / det,
                        (n1[:, 0] * rho - nn[:, 0] * r1) / det], 1)
        if np.abs(out - c0).max() > max_shift:  # found some other edge: keep the coarse ones
            return c0 + lo
        c = out
    return c + lo


def _rot_angle(Ra, Rb) -> float:
    return float(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1.0, 1.0)))


def marker_pose_candidates(corners, size, K, dist) -> list[tuple[np.ndarray, np.ndarray]]:
    """Both IPPE_SQUARE solutions ``(R, t)`` (marker -> camera) of one square marker."""
    n, rvecs, tvecs, _ = cv2.solvePnPGeneric(
        square_points(size), np.asarray(corners, float).reshape(4, 1, 2), K, dist,
        flags=cv2.SOLVEPNP_IPPE_SQUARE)
    out = []
    for r, t in zip(rvecs[:n], tvecs[:n]):
        out.append((cv2.Rodrigues(r)[0], np.asarray(t, float).ravel()))
    return out


def reprojection_rms(corners, size, R, t, K, dist) -> float:
    """RMS distance (px) between a square marker's detected corners and those its pose
    ``(R, t)`` projects: 8 numbers fitted by 6, so a pose fitted to image noise leaves a
    residual on the scale of that noise, and a misread corner (an edge locked on a
    finger, a blurred side) one many times larger, where the tip's error is largest."""
    uv, _ = cv2.projectPoints(square_points(size), cv2.Rodrigues(np.asarray(R, float))[0],
                              np.asarray(t, float), K, dist)
    d = uv.reshape(4, 2) - np.asarray(corners, float).reshape(4, 2)
    return float(np.sqrt((d**2).sum(1).mean()))


def choose_pose(candidates, prior_R: np.ndarray | None = None,
                prior_normal: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Pick the IPPE solution nearest the prior: the previous rotation if given, else the
    one whose normal (third column, camera frame) is nearest ``prior_normal``."""
    if len(candidates) == 1:
        return candidates[0]
    if prior_R is not None:
        return min(candidates, key=lambda c: _rot_angle(c[0], prior_R))
    if prior_normal is not None:
        n = np.asarray(prior_normal, float)
        return max(candidates, key=lambda c: float(c[0][:, 2] @ n))
    return candidates[0]


class PaperFrame:
    """Camera-to-paper transform from the desk markers, averaged then frozen.

    ``add(detections)`` collects the desk markers' corners of one frame; after
    ``frames`` frames with at least ``min_markers`` of them, ``solve`` averages each
    marker's corners (the camera does not move), solves the planar PnP on all of them
    and freezes the result: ``R, t`` map paper points into the camera frame.
    """

    def __init__(self, layout: Layout, K, dist, frames: int = 10, min_markers: int = 2):
        self.layout, self.K, self.dist = layout, K, dist
        self.frames, self.min_markers = frames, min_markers
        self.reset()

    def reset(self) -> None:
        """Forget the frame and collect again (re-estimation on request)."""
        self.seen: dict[int, list[np.ndarray]] = {}
        self.n = 0
        self.R = self.t = None
        self.rms = None

    @property
    def ready(self) -> bool:
        return self.R is not None

    def add(self, detections: dict[int, np.ndarray]) -> bool:
        """Fold in one frame; returns True once the frame is solved (and frozen)."""
        if self.ready:
            return True
        found = {i: c for i, c in detections.items() if i in self.layout.desk}
        if len(found) < self.min_markers:
            return False
        for i, c in found.items():
            self.seen.setdefault(i, []).append(c)
        self.n += 1
        if self.n >= self.frames:
            self.solve()
        return self.ready

    def solve(self) -> None:
        obj, img = [], []
        for i, cs in self.seen.items():
            obj.append(self.layout.desk[i])
            img.append(np.mean(cs, axis=0))
        obj, img = np.concatenate(obj), np.concatenate(img)
        ok, r, t = cv2.solvePnP(obj, img.reshape(-1, 1, 2), self.K, self.dist,
                                flags=cv2.SOLVEPNP_IPPE)
        if not ok:
            return
        r, t = cv2.solvePnPRefineLM(obj, img.reshape(-1, 1, 2), self.K, self.dist, r, t)
        proj, _ = cv2.projectPoints(obj, r, t, self.K, self.dist)
        self.rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, 1))))
        self.R, self.t = cv2.Rodrigues(r)[0], np.asarray(t, float).ravel()

    def to_paper(self, p_cam: np.ndarray) -> np.ndarray:
        return self.R.T @ (np.asarray(p_cam, float) - self.t)

    def normal_in_camera(self) -> np.ndarray:
        return self.R @ self.layout.paper_normal
