"""A calibration board held up to the virtual webcam (``jacctl serve --charuco``).

`jacctl calibrate camera` needs a printed ChArUco board seen from several angles; the
desk scene has none. With ``--charuco`` the virtual webcam shows the board that
`jacctl markers --charuco` prints (the calibrate command's defaults: 7 x 5 squares of
30 mm, 22 mm markers, ``DICT_5X5_100``) in front of the scene, as a person holds it up to
a webcam: a new pose every ``hold`` s from a fixed sequence (facing the camera, then
tilted 25-35 deg about either axis, off-centre, some farther), cycled for as long
as the server runs.

The board is a plane, so its image is exact without rendering it in MuJoCo: each board
point X (board frame, m) is seen at ``K (R X + t)``, the homography
``K [r1 r2 t]`` of the camera's own intrinsics (those ``intrinsics.json`` holds), warped
onto the rendered frame before the webcam's blur and noise. What the calibration should
find is therefore known: ``intrinsics.json`` (no lens distortion).
"""

from __future__ import annotations

import cv2
import numpy as np

#: (tilt about the board's x, tilt about its y (deg), centre offset as a fraction of the
#: image (x, y), distance as a multiple of the facing distance)
POSES = (
    (0, 0, (0.0, 0.0), 1.0), (30, 0, (0.08, 0.0), 1.0), (-30, 0, (-0.08, 0.05), 1.0),
    (0, 30, (0.0, 0.06), 1.0), (0, -30, (0.05, -0.06), 1.0), (25, 25, (0.1, 0.06), 1.2),
    (-25, 25, (-0.1, 0.06), 1.2), (25, -25, (0.1, -0.06), 1.1), (-25, -25, (-0.1, -0.06), 1.1),
    (35, 10, (0.0, -0.05), 1.1), (-10, 35, (0.08, 0.05), 1.1), (15, -35, (-0.08, 0.0), 1.0),
)


def _rot(ax_deg: float, ay_deg: float) -> np.ndarray:
    a, b = np.radians(ax_deg), np.radians(ay_deg)
    rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    return rx @ ry


class HeldBoard:
    """The ChArUco board in front of a camera of intrinsics ``K`` and ``size`` (w, h)."""

    def __init__(self, K, size, squares=(7, 5), square: float = 0.03,
                 marker: float = 0.022, hold: float = 1.0):
        from jacctl_plugins.aruco.calib import charuco_board

        self.K, (self.w, self.h) = np.asarray(K, float), (int(size[0]), int(size[1]))
        self.board = charuco_board(squares[0], squares[1], square, marker)
        self.size_m = np.array([squares[0] * square, squares[1] * square])
        self.hold = hold
        # facing the camera at the distance where the board spans half the image's width
        # or 0.45 of its height, whichever is farther: every pose then stays in the frame
        self.facing = float(max(self.K[0, 0] * self.size_m[0] / (0.5 * self.w),
                                self.K[1, 1] * self.size_m[1] / (0.45 * self.h)))
        # the printed image at the frame's own pixel scale when facing (warping a finer
        # print down aliases the square edges: the calibration's reprojection error grew
        # from 0.08 to 0.3 px with it), in whole pixels per square (else OpenCV draws the
        # board inside the image with margins of its own, and K came out 2 % off)
        sq_px = max(8, int(round(square * self.K[0, 0] / self.facing)))
        self.px_per_m = sq_px / square
        px = (sq_px * np.asarray(squares)).astype(int)
        self.margin = int(round(0.01 * self.px_per_m))  # the white paper around the squares
        self.image = cv2.copyMakeBorder(self.board.generateImage((int(px[0]), int(px[1]))),
                                        self.margin, self.margin, self.margin, self.margin,
                                        cv2.BORDER_CONSTANT, value=255)

    def pose(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The board's rotation and centre in the camera frame (x right, y down, z ahead)
        at ``t`` s after the first frame."""
        ax, ay, (fx, fy), k = POSES[int(t // self.hold) % len(POSES)]
        z = self.facing * k
        c = np.array([fx * self.w * z / self.K[0, 0], fy * self.h * z / self.K[1, 1], z])
        return _rot(ax, ay), c

    def homography(self, t: float) -> np.ndarray:
        """Board-image pixels -> frame pixels at ``t``."""
        R, c = self.pose(t)
        # board image pixel (u, v) -> board-plane point (x, y, 0), centred, y down; a
        # pixel's centre is half a pixel in from its edge (OpenCV's pixel coordinates)
        k, o = 1 / self.px_per_m, (self.margin - 0.5) / self.px_per_m
        S = np.array([[k, 0, -(o + self.size_m[0] / 2)], [0, k, -(o + self.size_m[1] / 2)],
                      [0, 0, 1.0]])
        P = self.K @ np.column_stack([R[:, 0], R[:, 1], c])
        return P @ S

    def paint(self, img: np.ndarray, t: float) -> np.ndarray:
        """``img`` (BGR or grey, the frame's size) with the board in front of it."""
        H = self.homography(t)
        warped = cv2.warpPerspective(self.image, H, (self.w, self.h), flags=cv2.INTER_LINEAR)
        mask = cv2.warpPerspective(np.full(self.image.shape, 255, np.uint8), H,
                                   (self.w, self.h), flags=cv2.INTER_NEAREST) > 0
        out = img.copy()
        out[mask] = warped[mask][:, None] if out.ndim == 3 else warped[mask]
        return out
