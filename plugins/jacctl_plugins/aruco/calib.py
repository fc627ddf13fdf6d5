"""Camera calibration from ChArUco views, pivot calibration of the pen tip, printable pages.

* :func:`charuco_board` / :func:`calibrate_camera`: intrinsics from images of a ChArUco
  board (``cv2.aruco.CharucoDetector`` + ``cv2.calibrateCamera``), with the RMS
  reprojection error. The board uses its own dictionary (DICT_5X5_100) so it never
  collides with the desk and pen markers.
* :func:`pivot_calibration`: the pen tip in the pen-marker frame from marker poses
  recorded while the pen pivots about its tip held still: solve
  ``R_i p_tip + t_i = p_pivot`` for ``p_tip`` (marker frame) and ``p_pivot`` (least
  squares), residual = RMS of ``|R_i p_tip + t_i - p_pivot|``.
* :func:`marker_page`: the desk board and the pen marker at true size on an A4 page.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import cv2
import numpy as np

from jacctl import JacctlError

from .detect import Layout, MarkerDetector, choose_pose, dictionary, marker_pose_candidates

BOARD_DICT = "DICT_5X5_100"
IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def charuco_board(squares_x: int = 7, squares_y: int = 5, square: float = 0.03,
                  marker: float = 0.022, dictionary_name: str = BOARD_DICT):
    return cv2.aruco.CharucoBoard((squares_x, squares_y), square, marker,
                                  dictionary(dictionary_name))


def image_files(folder: str | Path) -> list[Path]:
    folder = Path(folder)
    if not folder.is_dir():
        raise JacctlError(f"{folder} is not a folder of images")
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_EXT)
    if not files:
        raise JacctlError(f"no images ({', '.join(IMAGE_EXT)}) in {folder}")
    return files


def read_gray(path: Path) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise JacctlError(f"cannot read image {path}")
    return img


def charuco_points(board, gray: np.ndarray, min_corners: int = 6):
    """Object and image points of the ChArUco corners seen in one image (or None)."""
    det = cv2.aruco.CharucoDetector(board)
    cc, cids, _, _ = det.detectBoard(gray)
    if cids is None or len(cids) < min_corners:
        return None
    obj, img = board.matchImagePoints(cc, cids)
    if obj is None or len(obj) < min_corners:
        return None
    return obj.reshape(-1, 3).astype(np.float32), img.reshape(-1, 2).astype(np.float32)


def calibrate_camera(images, board=None, fix_k3: bool = True) -> dict:
    """Intrinsics from grey images of a ChArUco board.

    Returns dict(K, dist, rms (px), size (w, h), used (number of views), per_view (px)).
    """
    board = board if board is not None else charuco_board()
    objs, imgs, size = [], [], None
    for g in images:
        if size is None:
            size = (g.shape[1], g.shape[0])
        elif (g.shape[1], g.shape[0]) != size:
            raise JacctlError("calibration images differ in size")
        pts = charuco_points(board, g)
        if pts is not None:
            objs.append(pts[0])
            imgs.append(pts[1])
    if len(objs) < 3:
        raise JacctlError(f"the ChArUco board was found in {len(objs)} images; at least 3 "
                          f"(better 15+, tilted, covering the frame) are needed")
    flags = cv2.CALIB_FIX_K3 if fix_k3 else 0
    rms, K, dist, rvecs, tvecs = cv2.calibrateCamera(objs, imgs, size, None, None, flags=flags)
    per_view = []
    for o, i, r, t in zip(objs, imgs, rvecs, tvecs):
        p, _ = cv2.projectPoints(o, r, t, K, dist)
        per_view.append(float(np.sqrt(np.mean(np.sum((p.reshape(-1, 2) - i) ** 2, 1)))))
    return dict(K=K, dist=dist.ravel(), rms=float(rms), size=size, used=len(objs),
                per_view=per_view)


def pivot_calibration(Rs, ts, robust: bool = True) -> tuple[np.ndarray, np.ndarray, float]:
    """``(p_tip in the marker frame, pivot point, RMS residual)`` from marker poses
    ``x = R_i p + t_i`` (any common frame) taken while the pen pivots about its tip.
    ``robust``: solve again without views whose residual exceeds 3x the median."""
    Rs, ts = np.asarray(Rs, float), np.asarray(ts, float).reshape(-1, 3)
    if len(Rs) < 4:
        raise JacctlError(f"pivot calibration needs at least 4 poses, got {len(Rs)}")
    A = np.concatenate([np.hstack([R, -np.eye(3)]) for R in Rs])
    b = -ts.reshape(-1)
    sol, *_ = np.linalg.lstsq(A, b, rcond=None)
    if np.linalg.matrix_rank(A) < 6:
        raise JacctlError("the poses do not pivot enough to locate the tip: tilt the pen "
                          "in two directions about its tip")
    p, pivot = sol[:3], sol[3:]
    res = np.linalg.norm(np.einsum("nij,j->ni", Rs, p) + ts - pivot, axis=1)
    if robust and len(Rs) >= 8:  # one pass without the views far off the others
        keep = res <= max(3 * np.median(res), 1e-4)
        if 4 <= keep.sum() < len(Rs):
            return pivot_calibration(Rs[keep], ts[keep], robust=False)
    return p, pivot, float(np.sqrt(np.mean(res**2)))


def poses_from_images(images, layout: Layout, K, dist) -> tuple[list, list]:
    """Pen-marker poses (camera frame) in pivot images.

    The IPPE branch of each view is chosen by the pivot itself (views far apart in
    angle share no useful previous pose): start from the branch facing the camera
    most, solve the pivot, re-pick in every view the branch whose tip lands nearest the
    pivot, and repeat until the choice settles.
    """
    det = MarkerDetector(layout.dictionary, ids=[layout.pen_id])
    cands = []
    for g in images:
        c = det.detect(g).get(layout.pen_id)
        if c is not None:
            cands.append(marker_pose_candidates(c, layout.pen_size, K, dist))
    if len(cands) < 4:
        raise JacctlError(f"the pen marker (id {layout.pen_id}) was found in {len(cands)} "
                          f"images; at least 4 are needed")
    pick = [choose_pose(c, None, np.array([0.0, 0.0, -1.0])) for c in cands]
    for _ in range(10):
        p, pivot, _ = pivot_calibration([R for R, _ in pick], [t for _, t in pick])
        new = [min(c, key=lambda rt: np.linalg.norm(rt[0] @ p + rt[1] - pivot)) for c in cands]
        if all(a is b for a, b in zip(new, pick)):
            break
        pick = new
    # views seen nearly edge-on (> 65 deg) give poor rotations: leave them out
    keep = [(R, t) for R, t in pick if -R[:, 2] @ (t / np.linalg.norm(t)) > np.cos(np.deg2rad(65))]
    if len(keep) >= 4:
        pick = keep
    return [R for R, _ in pick], [t for _, t in pick]


def load_poses(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Recorded poses: JSON ``[{"R": 3x3 | "rvec": 3, "t": 3}, ...]`` or CSV rows
    ``rx, ry, rz, tx, ty, tz`` (Rodrigues vector, metres)."""
    import json

    path = Path(path)
    try:
        if path.suffix.lower() == ".json":
            rows = json.loads(path.read_text())
            Rs = [np.asarray(r["R"], float) if "R" in r else
                  cv2.Rodrigues(np.asarray(r["rvec"], float))[0] for r in rows]
            ts = [np.asarray(r["t"], float) for r in rows]
        else:
            a = np.loadtxt(path, delimiter=",", comments="#", ndmin=2)
            Rs = [cv2.Rodrigues(r[:3])[0] for r in a]
            ts = [r[3:6] for r in a]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise JacctlError(f"cannot read poses from {path}: {exc}") from None
    return np.array(Rs), np.array(ts)


# --- printable page --------------------------------------------------------------------

A4_MM = (210.0, 297.0)


def _marker_px(mid: int, dict_name: str, side_px: int) -> np.ndarray:
    return cv2.aruco.generateImageMarker(dictionary(dict_name), int(mid), side_px, borderBits=1)


def marker_page(layout_kw: dict | None = None, dpi: int = 300) -> np.ndarray:
    """A4 page (grey uint8 at ``dpi``): the desk board (origin, +x, +y markers at their
    printed spacing, with axes), the pen marker, ids, sizes and a 100 mm scale bar."""
    kw = dict(dictionary="DICT_4X4_50", desk_ids=(0, 1, 2), pen_id=10, desk_size=0.04,
              spacing=0.12, pen_size=0.03)
    kw.update(layout_kw or {})
    px_per_mm = dpi / 25.4
    W, H = (int(round(v * px_per_mm)) for v in A4_MM)
    page = np.full((H, W), 255, np.uint8)

    def mm(v):
        return int(round(v * px_per_mm))

    font = cv2.FONT_HERSHEY_SIMPLEX
    fs = dpi / 300 * 0.9
    th = max(1, dpi // 150)
    # paper origin: 35 mm from the left, 75 mm above the bottom edge
    ox, oy = 35.0, A4_MM[1] - 75.0
    side = kw["desk_size"] * 1000
    sp = kw["spacing"] * 1000
    for mid, (dx, dy), label in zip(kw["desk_ids"], [(0, 0), (1, 0), (0, 1)],
                                    ["origin", "+x", "+y"]):
        cx, cy = ox + dx * sp, oy - dy * sp
        img = _marker_px(mid, kw["dictionary"], mm(side))
        x0, y0 = mm(cx - side / 2), mm(cy - side / 2)
        page[y0:y0 + img.shape[0], x0:x0 + img.shape[1]] = img
        cv2.putText(page, f"id {mid} ({label}) {side:g} mm", (x0, y0 + mm(side) + mm(6)),
                    font, fs, 0, th, cv2.LINE_AA)
    # axes from the origin marker centre
    o = (mm(ox), mm(oy))
    cv2.arrowedLine(page, (mm(ox + side / 2 + 5), o[1]), (mm(ox + sp - side / 2 - 5), o[1]), 0,
                    th, tipLength=0.05)
    cv2.arrowedLine(page, (o[0], mm(oy - side / 2 - 5)), (o[0], mm(oy - sp + side / 2 + 12)), 0,
                    th, tipLength=0.05)
    cv2.putText(page, "x", (mm(ox + sp / 2), o[1] - mm(3)), font, fs, 0, th, cv2.LINE_AA)
    cv2.putText(page, "y", (o[0] + mm(3), mm(oy - sp / 2)), font, fs, 0, th, cv2.LINE_AA)
    # pen marker, top right, with a cut line 3 mm outside its white margin
    pside = kw["pen_size"] * 1000
    px, py = A4_MM[0] - 60.0, 40.0
    img = _marker_px(kw["pen_id"], kw["dictionary"], mm(pside))
    page[mm(py):mm(py) + img.shape[0], mm(px):mm(px) + img.shape[1]] = img
    m = pside * 0.25
    cv2.rectangle(page, (mm(px - m), mm(py - m)), (mm(px + pside + m), mm(py + pside + m)), 160,
                  1)
    cv2.putText(page, f"pen marker id {kw['pen_id']}, {pside:g} mm", (mm(px - 25), mm(py - 9)),
                font, fs, 0, th, cv2.LINE_AA)
    # scale bar and legend
    y = mm(A4_MM[1] - 20)
    cv2.line(page, (mm(20), y), (mm(120), y), 0, th * 2)
    for k in range(11):
        cv2.line(page, (mm(20 + 10 * k), y - mm(2 if k % 5 else 4)), (mm(20 + 10 * k), y), 0, th)
    cv2.putText(page, f"100 mm (check the print scale)  {kw['dictionary']}  {dpi} dpi",
                (mm(20), y + mm(7)), font, fs * 0.8, 0, th, cv2.LINE_AA)
    cv2.putText(page, f"jacctl desk board: paper origin = centre of id {kw['desk_ids'][0]}, "
                f"spacing {sp:g} mm", (mm(20), mm(15)), font, fs * 0.8, 0, th, cv2.LINE_AA)
    return page


def charuco_page(board=None, dpi: int = 300, square_mm: float = 30.0) -> np.ndarray:
    """An A4 page with the calibration ChArUco board at true size (square_mm squares)."""
    board = board if board is not None else charuco_board()
    sx, sy = board.getChessboardSize()
    px_per_mm = dpi / 25.4
    W, H = (int(round(v * px_per_mm)) for v in A4_MM)
    bw, bh = int(round(sx * square_mm * px_per_mm)), int(round(sy * square_mm * px_per_mm))
    img = board.generateImage((bw, bh), marginSize=0, borderBits=1)
    img = np.rot90(img) if bw > W else img
    page = np.full((H, W), 255, np.uint8)
    y0, x0 = (H - img.shape[0]) // 2, (W - img.shape[1]) // 2
    page[y0:y0 + img.shape[0], x0:x0 + img.shape[1]] = img
    cv2.putText(page, f"ChArUco {sx}x{sy}, squares {square_mm:g} mm, {BOARD_DICT}, {dpi} dpi",
                (int(20 * px_per_mm), int(15 * px_per_mm)), cv2.FONT_HERSHEY_SIMPLEX,
                dpi / 300 * 0.8, 0, max(1, dpi // 150), cv2.LINE_AA)
    return page


def write_page(page: np.ndarray, path: str | Path, dpi: int) -> None:
    """PNG (with its DPI) or a one-page PDF at true size (the page embedded losslessly)."""
    path = Path(path)
    if path.suffix.lower() == ".pdf":
        H, W = page.shape
        wpt, hpt = W * 72.0 / dpi, H * 72.0 / dpi
        data = zlib.compress(np.ascontiguousarray(page).tobytes(), 9)
        content = f"q {wpt:.3f} 0 0 {hpt:.3f} 0 0 cm /Im0 Do Q".encode()
        objs = [
            b"<< /Type /Catalog /Pages 2 0 R >>",
            b"<< /Type /Pages /Kids [3 0 R] /Count 1 >>",
            f"<< /Type /Page /Parent 2 0 R /MediaBox [0 0 {wpt:.3f} {hpt:.3f}] "
            f"/Resources << /XObject << /Im0 5 0 R >> >> /Contents 4 0 R >>".encode(),
            b"<< /Length %d >>\nstream\n" % len(content) + content + b"\nendstream",
            (f"<< /Type /XObject /Subtype /Image /Width {W} /Height {H} /ColorSpace /DeviceGray "
             f"/BitsPerComponent 8 /Filter /FlateDecode /Length {len(data)} >>\nstream\n").encode()
            + data + b"\nendstream",
        ]
        out = bytearray(b"%PDF-1.4\n")
        offsets = []
        for k, o in enumerate(objs, 1):
            offsets.append(len(out))
            out += f"{k} 0 obj\n".encode() + o + b"\nendobj\n"
        xref = len(out)
        out += f"xref\n0 {len(objs) + 1}\n0000000000 65535 f \n".encode()
        for off in offsets:
            out += f"{off:010d} 00000 n \n".encode()
        out += (f"trailer\n<< /Size {len(objs) + 1} /Root 1 0 R >>\n"
                f"startxref\n{xref}\n%%EOF\n").encode()
        path.write_bytes(bytes(out))
        return
    ok, buf = cv2.imencode(path.suffix or ".png", page)
    if not ok:
        raise JacctlError(f"cannot write {path}: unknown image type")
    data = bytearray(buf.tobytes())
    if path.suffix.lower() == ".png":
        data = _png_with_dpi(bytes(data), dpi)
    path.write_bytes(bytes(data))


def _png_with_dpi(png: bytes, dpi: int) -> bytes:
    """Insert a pHYs chunk (pixels per metre) after IHDR so viewers print at true size."""
    import struct

    ppm = int(round(dpi / 0.0254))
    body = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)
    ihdr_end = 8 + 4 + 4 + 13 + 4
    return png[:ihdr_end] + chunk + png[ihdr_end:]
