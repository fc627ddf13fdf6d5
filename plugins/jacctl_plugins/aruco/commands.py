"""``jacctl calibrate camera``, ``jacctl calibrate tip`` and ``jacctl markers``."""

from __future__ import annotations

import json
import time
from pathlib import Path

import click
import numpy as np

from jacctl import JacctlError


@click.group("calibrate")
def calibrate_group():
    """Calibrate the webcam (intrinsics) and the pen (marker-to-tip offset)."""


@calibrate_group.command("camera")
@click.option("--images", type=click.Path(file_okay=False),
              help="folder of ChArUco board images (else: a live camera)")
@click.option("--device", default="0", show_default=True, help="camera index or path (live)")
@click.option("--width", default=1280, show_default=True, help="requested width (live)")
@click.option("--height", default=720, show_default=True, help="requested height (live)")
@click.option("--frames", default=25, show_default=True,
              help="views to collect from the live camera")
@click.option("--interval", default=1.0, show_default=True,
              help="seconds between live views (move the board meanwhile)")
@click.option("--squares", default="7x5", show_default=True, help="board squares XxY")
@click.option("--square", default=0.03, show_default=True, help="square side (m, as printed)")
@click.option("--marker", default=0.022, show_default=True, help="marker side (m, as printed)")
@click.option("--out", required=True, type=click.Path(dir_okay=False),
              help="intrinsics file to write (.json, or .yaml/.yml for OpenCV YAML)")
def calibrate_camera_cmd(images, device, width, height, frames, interval, squares, square,
                         marker, out):
    """Camera intrinsics from a ChArUco board (print it with `jacctl markers --charuco`)."""
    from .calib import calibrate_camera, charuco_board, charuco_points, image_files, read_gray
    from .camera import save_intrinsics

    try:
        sx, sy = (int(v) for v in squares.lower().split("x"))
    except ValueError:
        raise JacctlError(f"--squares {squares!r}: expected e.g. 7x5") from None
    board = charuco_board(sx, sy, square, marker)
    if images:
        views = [read_gray(p) for p in image_files(images)]
        source = f"{len(views)} images in {images}"
    else:
        views = _live_views(device, (width, height), frames, interval,
                            lambda g: charuco_points(board, g) is not None)
        source = f"{len(views)} live views from camera {device}"
    r = calibrate_camera(views, board)
    save_intrinsics(out, r["K"], r["dist"], r["size"], r["rms"], views_used=r["used"],
                    board=f"ChArUco {sx}x{sy} {square} m / {marker} m")
    K = r["K"]
    click.echo(f"calibrated from {r['used']} of {source}: {r['size'][0]}x{r['size'][1]}, "
               f"fx {K[0, 0]:.1f} fy {K[1, 1]:.1f} cx {K[0, 2]:.1f} cy {K[1, 2]:.1f} px")
    click.echo(f"reprojection error {r['rms']:.3f} px (RMS); worst view "
               f"{max(r['per_view']):.3f} px")
    click.echo(f"wrote {out}")


@calibrate_group.command("tip")
@click.option("--images", type=click.Path(file_okay=False),
              help="folder of images of the pen pivoting about its tip")
@click.option("--poses", type=click.Path(dir_okay=False),
              help="recorded pen-marker poses instead (.json or .csv, see docs/perception.md)")
@click.option("--device", help="camera index, path or stream URL: views taken live while "
                               "the pen pivots (instead of --images)")
@click.option("--frames", default=20, show_default=True,
              help="views with the pen marker to collect live")
@click.option("--interval", default=0.6, show_default=True,
              help="seconds between live views (tilt the pen meanwhile)")
@click.option("--intrinsics", type=click.Path(dir_okay=False),
              help="camera intrinsics file (with --images or --device)")
@click.option("--pen-id", default=10, show_default=True, help="pen marker id")
@click.option("--pen-size", default=0.03, show_default=True, help="pen marker side (m)")
@click.option("--dictionary", default="DICT_4X4_50", show_default=True)
@click.option("--out", required=True, type=click.Path(dir_okay=False),
              help="tip file to write (JSON, read by sensor.tip_file)")
def calibrate_tip_cmd(images, poses, device, frames, interval, intrinsics, pen_id, pen_size,
                      dictionary, out):
    """Pivot calibration: the pen-marker-to-tip offset from poses about a fixed tip."""
    from .calib import image_files, load_poses, pivot_calibration, poses_from_images, read_gray
    from .camera import load_intrinsics
    from .detect import Layout, MarkerDetector

    if sum(bool(v) for v in (images, poses, device)) != 1:
        raise JacctlError("give one of --images or --device (with --intrinsics), or --poses")
    if images or device:
        if not intrinsics:
            raise JacctlError(f"--{'images' if images else 'device'} needs --intrinsics "
                              "(from `jacctl calibrate camera`)")
        K, dist, _ = load_intrinsics(intrinsics)
        lay = Layout.printed(dictionary, pen_id=pen_id, pen_size=pen_size)
        if images:
            views = [read_gray(p) for p in image_files(images)]
            src = f"images with the pen marker in {images}"
        else:
            det = MarkerDetector(lay.dictionary, ids=[pen_id])
            views = _live_views(device, (1280, 720), frames, interval,
                                lambda g: det.detect(g).get(pen_id) is not None)
            src = f"live views from camera {device}"
        Rs, ts = poses_from_images(views, lay, K, dist)
        src = f"{len(Rs)} {src}"
    else:
        Rs, ts = load_poses(poses)
        src = f"{len(Rs)} poses from {poses}"
    p, pivot, res = pivot_calibration(Rs, ts)
    Path(out).write_text(json.dumps({
        "tip_offset": p.tolist(), "residual_mm": res * 1e3, "poses": len(Rs),
        "pivot": pivot.tolist(), "pen_id": pen_id, "pen_size": pen_size}, indent=2) + "\n")
    click.echo(f"tip offset in the marker frame: [{p[0]:.5f}, {p[1]:.5f}, {p[2]:.5f}] m "
               f"(|p| = {np.linalg.norm(p) * 1e3:.1f} mm) from {src}")
    click.echo(f"pivot residual {res * 1e3:.3f} mm (RMS)")
    click.echo(f"wrote {out}")


def _live_views(device, size, frames: int, interval: float, accept) -> list:
    """``frames`` gray views from the live camera ``device`` (requested at ``size``) that
    ``accept`` takes, one every ``interval`` s at most (the board or pen is moved
    meanwhile)."""
    from .camera import WebcamSource

    cam = WebcamSource(device, *size, gray=True)
    cam.open()
    views: list = []
    try:
        t_next = time.monotonic()
        while len(views) < frames:
            _, g = cam.grab()
            if time.monotonic() >= t_next and accept(g):
                views.append(g)
                t_next = time.monotonic() + interval
                click.echo(f"view {len(views)}/{frames}", err=True)
    finally:
        cam.close()
    return views


@click.command("markers")
@click.option("--out", required=True, type=click.Path(dir_okay=False),
              help="page to write: .pdf or .png (A4, true size)")
@click.option("--dpi", default=300, show_default=True, help="resolution of the page")
@click.option("--charuco", is_flag=True, help="print the calibration ChArUco board instead")
@click.option("--desk-size", default=0.04, show_default=True, help="desk marker side (m)")
@click.option("--spacing", default=0.12, show_default=True, help="desk marker spacing (m)")
@click.option("--pen-size", default=0.03, show_default=True, help="pen marker side (m)")
@click.option("--pen-id", default=10, show_default=True)
@click.option("--desk-ids", default="0,1,2", show_default=True, help="origin, +x, +y ids")
def markers_cmd(out, dpi, charuco, desk_size, spacing, pen_size, pen_id, desk_ids):
    """A print-ready page: the desk board (paper frame) and the pen marker, at true size."""
    from .calib import charuco_page, marker_page, write_page

    if not 72 <= dpi <= 1200:
        raise JacctlError(f"--dpi {dpi}: allowed 72..1200")
    if charuco:
        page = charuco_page(dpi=dpi)
        what = "ChArUco 7x5 calibration board, 30 mm squares"
    else:
        try:
            ids = tuple(int(v) for v in desk_ids.split(","))
            assert len(ids) == 3
        except (ValueError, AssertionError):
            raise JacctlError(f"--desk-ids {desk_ids!r}: expected three ids, e.g. 0,1,2") \
                from None
        if spacing * 1000 > 150 or desk_size * 1000 > 60 or pen_size * 1000 > 45:
            raise JacctlError("the board does not fit on A4: spacing <= 0.15, desk-size "
                              "<= 0.06, pen-size <= 0.045 m")
        page = marker_page(dict(desk_ids=ids, pen_id=pen_id, desk_size=desk_size,
                                spacing=spacing, pen_size=pen_size), dpi)
        what = (f"desk ids {ids} ({desk_size * 1000:g} mm, spacing {spacing * 1000:g} mm), "
                f"pen id {pen_id} ({pen_size * 1000:g} mm)")
    write_page(page, out, dpi)
    click.echo(f"wrote {out}: A4 at {dpi} dpi, print at 100 % (no fit-to-page): {what}")
