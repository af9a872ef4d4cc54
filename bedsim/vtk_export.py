"""The grains as VTK files for ParaView: one file of points per frame and a ``.pvd``
collection that ParaView opens as an animation (``bedsim export vtk``).

Each frame is written by meshio as a VTK XML unstructured grid (``.vtu``) whose cells
are single vertices, one per grain: the points form a point cloud just as a points-only
PolyData would (show it with ParaView's *Point Gaussian* representation, radius scaled
by ``diameter``), and meshio writes no ``.vtp``. Point data, one value per grain:

    diameter [m], velocity [m s-1] (3 components u, v, w), exposure [1] (NaN where the
    flow does not reach the grain), state (0 static, 1 mobile)

Point coordinates are in metres. The ``.pvd`` file lists the frames with their times
[s since the run start]. The folder is written beside its target under a temporary name
and renamed into place, so a failed export leaves no half-written folder.
"""

from __future__ import annotations

import os
import shutil
import xml.etree.ElementTree as ElementTree
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bedsim.atomic import temporary_beside
from bedsim.errors import BedsimError, OutputExistsError
from bedsim.plot.bed_frames import BedFrames

__all__ = ["export_vtk", "check_export_target", "frame_file_name", "COLLECTION_NAME", "POINT_DATA"]

COLLECTION_NAME = "bed.pvd"
"""The time series file ParaView opens."""
POINT_DATA = ("diameter", "velocity", "exposure", "state")
"""The point data of every frame file."""


def frame_file_name(index: int) -> str:
    """The name of frame `index`'s file, e.g. ``bed_0003.vtu``."""
    return f"bed_{index:04d}.vtu"


def _frame_mesh(frames: BedFrames, index: int):
    """A meshio Mesh of the grains of frame `index`: points [m], vertex cells, point data."""
    import meshio

    n = frames.diameter.shape[0]
    points = np.column_stack((frames.x[index], frames.y[index], frames.z[index]))
    return meshio.Mesh(points, [("vertex", np.arange(n, dtype=np.int64)[:, None])], point_data={
        "diameter": frames.diameter.astype(np.float64),
        "velocity": frames.velocity[index].astype(np.float64),
        "exposure": frames.exposure[index].astype(np.float64),
        "state": frames.state[index].astype(np.int32),
    })


def _collection(frames: BedFrames) -> bytes:
    """The ``.pvd`` collection: one DataSet per frame, its time [s] and file."""
    root = ElementTree.Element("VTKFile", type="Collection", version="0.1", byte_order="LittleEndian")
    listed = ElementTree.SubElement(root, "Collection")
    for index in range(frames.count):
        ElementTree.SubElement(listed, "DataSet", timestep=repr(float(frames.time[index])), group="",
                               part="0", file=frame_file_name(index))
    ElementTree.indent(root)
    return ElementTree.tostring(root, encoding="utf-8", xml_declaration=True) + b"\n"


def check_export_target(out: Path, overwrite: bool) -> None:
    """Refuse an --out folder that exists (without --overwrite), is a file, or whose parent
    is missing."""
    if out.exists() and not out.is_dir():
        raise BedsimError(f"{out} is a file: give a folder for --out")
    if out.exists() and not overwrite:
        raise OutputExistsError(out)
    if not out.parent.is_dir():
        raise BedsimError(f"{out}: folder {out.parent} does not exist")


def export_vtk(frames: BedFrames, out: Path, *, overwrite: bool = False,
               progress: Callable[[int, int], None] | None = None) -> list[Path]:
    """Write every frame of `frames` into folder `out` (one ``.vtu`` each, then
    ``bed.pvd``); return the files written. The folder is built under a temporary name
    beside `out` and renamed onto it (replacing an old one only with `overwrite`).
    progress(done, total) after each frame."""
    import meshio

    check_export_target(out, overwrite)
    building = temporary_beside(out)
    building.mkdir()
    try:
        for index in range(frames.count):
            meshio.write(building / frame_file_name(index), _frame_mesh(frames, index), file_format="vtu")
            if progress is not None:
                progress(index + 1, frames.count)
        (building / COLLECTION_NAME).write_bytes(_collection(frames))
        if out.exists():
            retired = temporary_beside(out, "old")
            os.replace(out, retired)
            os.replace(building, out)
            shutil.rmtree(retired, ignore_errors=True)
        else:
            os.replace(building, out)
    except BaseException:
        shutil.rmtree(building, ignore_errors=True)
        raise
    return [out / frame_file_name(index) for index in range(frames.count)] + [out / COLLECTION_NAME]
