"""``reclaim calibrate``: chessboard calibration of one camera or a stereo pair, and the ruler
check of a rig.

    reclaim calibrate mono left*.jpg --board 9x6 --square 0.025 --out cam.yaml [--format ros]
    reclaim calibrate stereo --left left01.jpg --left ... --right right01.jpg ... --out rig.yaml
    reclaim calibrate check --rig rig.yaml --points points.csv
"""

from __future__ import annotations

from pathlib import Path

import typer

__all__ = ["register"]


def _board(board: str, square: float, kind: str, marker: float | None, dictionary: str):
    from ..geometry.calibrate import Board

    return Board.parse(board, square_m=square, kind=kind, marker_m=marker, dictionary=dictionary)


def _expand(paths: list[Path]) -> list[Path]:
    """Paths as given; a folder stands for the images inside it (sorted)."""
    out: list[Path] = []
    for p in paths:
        if p.is_dir():
            out.extend(sorted(q for q in p.iterdir()
                              if q.suffix.lower() in (".jpg", ".jpeg", ".png", ".tif", ".tiff", ".bmp")))
        else:
            out.append(p)
    return out


def _print_views(title: str, rows: list[tuple[str, str, str]], rms: float, lines: list[str]) -> None:
    from rich.console import Console
    from rich.table import Table

    t = Table(title=title)
    t.add_column("image")
    t.add_column("board")
    t.add_column("error (px)", justify="right")
    for r in rows:
        t.add_row(*r)
    con = Console()
    con.print(t)
    con.print(f"RMS reprojection error: {rms:.4f} px")
    for line in lines:
        con.print(line)


def _check_out(out: Path) -> None:
    """Fail before the work when the output cannot be written."""
    from ..errors import InputError

    parent = out.parent if str(out.parent) else Path(".")
    if out.is_dir() or not parent.is_dir():
        raise InputError("expected a file path in an existing folder", path=out)


def _err(v: float) -> str:
    return f"{v:.4f}" if v == v else "-"


def register(app: typer.Typer) -> None:
    """Add the ``calibrate`` sub-app (mono, stereo, check) to ``app``."""
    sub = typer.Typer(help="Calibrate cameras (chessboard / ChArUco) and check a rig.",
                      no_args_is_help=True)

    @sub.command("mono")
    def mono(
        images: list[Path] = typer.Argument(..., help="board images (files or folders)"),
        out: Path = typer.Option(..., "--out", "-o", help="calibration file to write"),
        board: str = typer.Option("9x6", help="inner corners COLSxROWS (ChArUco: squares)"),
        square: float = typer.Option(0.025, help="square size (m)"),
        fmt: str = typer.Option("opencv", "--format", help="opencv (FileStorage YAML) or ros"),
        name: str = typer.Option("monocular", help="camera (frame) name"),
        fix_aspect: bool = typer.Option(False, "--fix-aspect", help="keep fx = fy"),
        zero_tangent: bool = typer.Option(False, "--zero-tangent", help="fix p1 = p2 = 0"),
        kind: str = typer.Option("chessboard", help="chessboard or charuco"),
        marker: float | None = typer.Option(None, help="ChArUco marker size (m)"),
        dictionary: str = typer.Option("DICT_4X4_50", help="ChArUco ArUco dictionary"),
        min_images: int = typer.Option(3, help="fewest images with the board found"),
    ) -> None:
        """Calibrate one camera from board images."""
        from ..errors import InputError
        from ..geometry.calibrate import calibrate_mono
        from ..io.calibration import write_camera_info, write_opencv_yaml

        if fmt not in ("opencv", "ros"):
            raise InputError(f"--format: expected opencv or ros, found {fmt!r}")
        _check_out(out)
        res = calibrate_mono(_expand(images), board=_board(board, square, kind, marker, dictionary),
                             fix_aspect_ratio=fix_aspect, zero_tangent=zero_tangent,
                             min_images=min_images, camera_name=name)
        cam = res.camera
        if fmt == "ros":
            write_camera_info(out, cam.camera)
        else:
            write_opencv_yaml(out, cam.camera, extra={
                "avg_reprojection_error": res.rms_px, "nframes": len(res.used),
                "board_width": res.board.cols, "board_height": res.board.rows,
                "square_size": res.board.square_m, "flags": res.flags,
                "per_view_reprojection_errors": [v.error_px for v in res.used]})
        rows = [(v.name, "found" if v.found else f"not found: {v.reason}", _err(v.error_px))
                for v in res.views]
        _print_views(f"{name}: {len(res.used)} of {len(res.views)} images used", rows, res.rms_px, [
            f"fx = {cam.fx:.3f}  fy = {cam.fy:.3f}  cx = {cam.cx:.3f}  cy = {cam.cy:.3f} (px)",
            f"dist (k1 k2 p1 p2 k3) = {[round(float(v), 6) for v in cam.dist[:5]]}",
            f"written: {out}"])

    @sub.command("stereo")
    def stereo(
        left: list[Path] = typer.Option(..., "--left", help="left images (repeat, or a folder)"),
        right: list[Path] = typer.Option(..., "--right", help="right images, same order"),
        out: Path = typer.Option(..., "--out", "-o", help="rig file to write (OpenCV YAML)"),
        board: str = typer.Option("9x6", help="inner corners COLSxROWS (ChArUco: squares)"),
        square: float = typer.Option(0.025, help="square size (m)"),
        names: str = typer.Option("stereo,stereo_right", help="left,right camera frame names"),
        fix_aspect: bool = typer.Option(False, "--fix-aspect", help="keep fx = fy"),
        zero_tangent: bool = typer.Option(False, "--zero-tangent", help="fix p1 = p2 = 0"),
        fix_intrinsic: bool = typer.Option(False, "--fix-intrinsic",
                                           help="keep each camera's mono intrinsics"),
        kind: str = typer.Option("chessboard", help="chessboard or charuco"),
        marker: float | None = typer.Option(None, help="ChArUco marker size (m)"),
        dictionary: str = typer.Option("DICT_4X4_50", help="ChArUco ArUco dictionary"),
        min_pairs: int = typer.Option(3, help="fewest pairs with the board in both views"),
    ) -> None:
        """Calibrate a stereo pair: both cameras, R, T, E, F, rectification, baseline."""
        from ..errors import InputError
        from ..geometry.calibrate import calibrate_stereo
        from ..io.calibration import write_opencv_yaml

        nm = [n.strip() for n in names.split(",")]
        if len(nm) != 2 or not all(nm) or nm[0] == nm[1]:
            raise InputError(f"--names: expected two different names 'left,right', found {names!r}")
        _check_out(out)
        res = calibrate_stereo(_expand(left), _expand(right),
                               board=_board(board, square, kind, marker, dictionary),
                               fix_aspect_ratio=fix_aspect, zero_tangent=zero_tangent,
                               fix_intrinsic=fix_intrinsic, min_pairs=min_pairs,
                               names=(nm[0], nm[1]))
        rect = res.rectification()
        write_opencv_yaml(out, res.to_rig(), extra={
            "rms": res.rms_px, "baseline_m": res.baseline_m,
            "left_name": res.left.name, "right_name": res.right.name,
            "image_width": res.left.width, "image_height": res.left.height,
            "M1": res.left.K, "D1": res.left.dist, "M2": res.right.K, "D2": res.right.dist,
            "R": res.R, "T": res.T, "E": res.E, "F": res.F,
            "R1": rect.R1, "R2": rect.R2, "P1": rect.P1, "P2": rect.P2, "Q": rect.Q})
        rows = [(v.name, "found" if v.found else f"not used: {v.reason}",
                 f"{_err(v.error_px)} / {_err(e)}") for v, e in zip(res.views, res.right_errors,
                                                                     strict=True)]
        _print_views(f"stereo: {sum(v.found for v in res.views)} of {len(res.views)} pairs used "
                     "(error left / right)", rows, res.rms_px, [
                         f"baseline = {res.baseline_m * 1000:.2f} mm, T = "
                         f"{[round(float(v), 5) for v in res.T]} m",
                         f"left fx = {res.left.fx:.2f}, right fx = {res.right.fx:.2f} px; "
                         f"rectified f = {rect.focal_px:.2f} px",
                         f"written: {out}"])

    @sub.command("check")
    def check(
        rig: Path = typer.Option(..., "--rig", help="rig file (cameras, transforms, joints)"),
        points: Path = typer.Option(..., "--points", help="CSV: id,x_m,y_m,z_m,mono_u,mono_v,"
                                                          "stereo_u,stereo_v[,mono_depth_m,stereo_depth_m]"),
        mono_camera: str = typer.Option("monocular", "--mono", help="monocular camera name"),
        stereo_camera: str = typer.Option("stereo", "--stereo", help="stereo (left) camera name"),
        mono_angle: float = typer.Option(0.0, help="table angle of the monocular view (deg)"),
        stereo_angle: float = typer.Option(45.0, help="table angle of the stereo view (deg)"),
        json_out: Path | None = typer.Option(None, "--json", help="also write the result as JSON"),
    ) -> None:
        """Ruler check: error (mm) of the six transformations on hand-measured points."""
        import json

        from rich.console import Console
        from rich.table import Table

        from ..geometry.check import TRANSFORMATIONS, read_ruler_points, ruler_check
        from ..geometry.project import Projector
        from ..io._atomic import atomic_write
        from ..io.calibration import read_rig

        r, joints = read_rig(rig)
        res = ruler_check(read_ruler_points(points), Projector.from_rig(r, joints=joints),
                          mono=mono_camera, stereo=stereo_camera, mono_angle_deg=mono_angle,
                          stereo_angle_deg=stereo_angle)
        summ = res.summary()
        t = Table(title=f"ruler check: {len(res.ids)} points")
        for c in ("transformation", "n", "mean (mm)", "RMS (mm)", "max (mm)", "mean (px)"):
            t.add_column(c, justify="left" if c == "transformation" else "right")

        def f(v: float | int | None) -> str:
            return "-" if v is None else f"{v:.2f}"

        for name in TRANSFORMATIONS:
            s = summ[name]
            t.add_row(name, str(s["n"]), f(s["mean_mm"]), f(s["rms_mm"]), f(s["max_mm"]),
                      f(s["mean_px"]))
        pt = Table(title="per point (mm)")
        pt.add_column("id")
        for name in TRANSFORMATIONS:
            pt.add_column(name, justify="right")
        for row in res.per_point():
            pt.add_row(row["id"], *(f(row[f"{n}_mm"]) for n in TRANSFORMATIONS))
        con = Console()
        con.print(t)
        con.print(pt)
        if json_out is not None:
            atomic_write(json_out, json.dumps(res.to_dict(), indent=2, allow_nan=False))

    app.add_typer(sub, name="calibrate")
