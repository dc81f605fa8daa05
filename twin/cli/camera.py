"""``twin camera …``: the camera's intrinsics and lens distortion from checkerboard frames."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from twin.cli.common import console, require
from twin.errors import TwinError

app = typer.Typer(
    rich_markup_mode=None,
    help="Camera calibration: intrinsics and Brown–Conrady lens distortion.",
    no_args_is_help=True,
)


def _pattern(board: str) -> tuple[int, int]:
    parts = board.lower().split("x")
    ok = len(parts) == 2 and all(p.isdigit() and int(p) >= 2 for p in parts)
    require(ok, "--board", f"{board!r}: give the inner corners as COLUMNSxROWS, e.g. 9x6")
    return int(parts[0]), int(parts[1])


@app.command("calibrate")
def calibrate_command(
    frames: Annotated[
        Path, typer.Argument(help="A folder of checkerboard images (or a video of them).")
    ],
    board: Annotated[
        str, typer.Option("--board", help="Inner corners per row x per column, e.g. 9x6.")
    ],
    square_m: Annotated[float, typer.Option("--square-m", help="Side of one square, metres.")],
    out: Annotated[Path, typer.Option("--out", help="Camera file to write (JSON).")],
    radial_terms: Annotated[
        int,
        typer.Option(
            "--radial-terms", help="Radial coefficients: 2 (k1, k2; k3 = 0) or 3 (k1, k2, k3)."
        ),
    ] = 3,
) -> None:
    """Fit the camera's focal lengths, principal point and Brown–Conrady distortion (k1,
    k2, p1, p2, k3) to views of a checkerboard (OpenCV's calibrateCamera, corners refined
    to sub-pixel) and write them as the camera file that `twin track --camera` reads.

    Synopsis: twin camera calibrate FRAMES --board 9x6 --square-m 0.025 --out camera.json

    Prints the coefficients, the RMS reprojection error and the frames the board was not
    found in. Use 10 or more views that tilt the board and bring it into every corner of
    the frame: the radial terms are set by the image's edges. `--radial-terms 2` holds k3
    at 0 (a long or moderate lens, whose views cannot tell k3 from k2).
    """
    pattern = _pattern(board)
    require(square_m > 0, "--square-m", f"must be > 0 (got {square_m})")
    require(radial_terms in (2, 3), "--radial-terms", f"{radial_terms} is not 2 or 3")
    require(out.suffix.lower() == ".json", "--out", f"{out.name}: a camera file ends in .json")
    if not out.parent.is_dir():
        raise TwinError(f"--out: {out.parent} is not a folder")
    from twin.tracking.camera_calibration import calibrate, save_camera
    from twin.tracking.sources import iter_frames

    try:
        cal, missed = calibrate(iter_frames(frames), pattern, square_m, radial_terms=radial_terms)
    except TwinError as exc:  # name the footage
        raise TwinError(f"{frames}: {exc}") from None
    save_camera(cal, out)
    d = cal.distortion
    console.print(
        f"{cal.views} views ({len(missed)} without the board"
        + (f": frames {', '.join(map(str, missed[:10]))}" if missed else "")
        + f"), RMS reprojection error {cal.rms_reprojection_px:.3f} px"
    )
    console.print(
        f"focal {cal.focal_px[0]:.2f} / {cal.focal_px[1]:.2f} px, principal point "
        f"({cal.principal_point_px[0]:.2f}, {cal.principal_point_px[1]:.2f}) px"
    )
    console.print(
        f"k1 {d.k1:.6g}  k2 {d.k2:.6g}  k3 {d.k3:.6g}  p1 {d.p1:.6g}  p2 {d.p2:.6g} → {out}"
    )
