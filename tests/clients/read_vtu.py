"""Read arthro's ParaView files with VTK's own XML reader.

Usage: read_vtu.py [--values] FILE.vtu|FILE.pvd...

Each `.vtu` is read with `vtkXMLUnstructuredGridReader`; any VTK error or
warning while reading fails. A `.pvd` (ParaView's collection, which plain
VTK has no reader for) is parsed as XML and each data set it lists is read
the same way, relative to the `.pvd`'s folder.

Prints one JSON object: {file: {"points": n, "cells": n, "cell_types":
[...], "bounds": [...], "point_data": {name: {"components": c, "tuples": n,
"type": t}}, "cell_data": {...}}}; a `.pvd` maps to {"datasets": [{"name",
"file", "timestep", and the data set's summary}]}. With --values, every
array's values and the point coordinates are included too (small files
only). Exits non-zero with the reason on the first failure.
"""

import json
import os
import sys
import xml.etree.ElementTree as ET

from vtkmodules.vtkCommonCore import vtkCommand, vtkOutputWindow, vtkStringOutputWindow
from vtkmodules.vtkCommonDataModel import vtkCellTypes
from vtkmodules.vtkIOXML import vtkXMLUnstructuredGridReader


class Complaints:
    """Collects VTK error and warning events of one reader."""

    def __init__(self):
        self.seen = []

    def __call__(self, caller, event, data=None):
        self.seen.append(f"{event}: {data}" if data else event)


def flat(a):
    """All values of a VTK data array, tuple after tuple."""
    return [a.GetComponent(t, c) for t in range(a.GetNumberOfTuples()) for c in range(a.GetNumberOfComponents())]


def arrays(data, n, values):
    out = {}
    for i in range(data.GetNumberOfArrays()):
        a = data.GetArray(i)
        if a is None:
            raise ValueError(f"array {i} is not numeric")
        if a.GetNumberOfTuples() != n:
            raise ValueError(f"array {a.GetName()}: {a.GetNumberOfTuples()} tuples, expected {n}")
        entry = {
            "components": a.GetNumberOfComponents(),
            "tuples": a.GetNumberOfTuples(),
            "type": a.GetDataTypeAsString(),
        }
        if values:
            entry["values"] = flat(a)
        out[a.GetName()] = entry
    return out


def read_vtu(path, values):
    # Every message VTK prints while reading (parser errors come from helper
    # objects, not the reader) goes to this window and fails the file.
    log = vtkStringOutputWindow()
    vtkOutputWindow.SetInstance(log)
    reader = vtkXMLUnstructuredGridReader()
    complaints = Complaints()
    reader.AddObserver(vtkCommand.ErrorEvent, complaints)
    reader.AddObserver(vtkCommand.WarningEvent, complaints)
    if not reader.CanReadFile(path):
        raise ValueError(f"{path}: VTK cannot read it as an UnstructuredGrid")
    reader.SetFileName(path)
    reader.Update()
    said = log.GetOutput().strip()
    if complaints.seen or said or reader.GetErrorCode() != 0:
        raise ValueError(f"{path}: VTK reported {said or complaints.seen or reader.GetErrorCode()}")
    grid = reader.GetOutput()
    np_, nc = grid.GetNumberOfPoints(), grid.GetNumberOfCells()
    if np_ == 0 or nc == 0:
        raise ValueError(f"{path}: {np_} points, {nc} cells")
    types = vtkCellTypes()
    grid.GetCellTypes(types)
    out = {
        "points": np_,
        "cells": nc,
        "cell_types": sorted(types.GetCellType(i) for i in range(types.GetNumberOfTypes())),
        "bounds": list(grid.GetBounds()),
        "point_data": arrays(grid.GetPointData(), np_, values),
        "cell_data": arrays(grid.GetCellData(), nc, values),
    }
    if values:
        out["coordinates"] = flat(grid.GetPoints().GetData())
        out["connectivity"] = [
            [grid.GetCell(c).GetPointId(k) for k in range(grid.GetCell(c).GetNumberOfPoints())]
            for c in range(nc)
        ]
    return out


def read_pvd(path, values):
    root = ET.parse(path).getroot()
    if root.tag != "VTKFile" or root.get("type") != "Collection":
        raise ValueError(f"{path}: not a VTK Collection file")
    base = os.path.dirname(path)
    datasets = []
    for ds in root.iter("DataSet"):
        entry = {"name": ds.get("name"), "file": ds.get("file"), "timestep": ds.get("timestep")}
        entry.update(read_vtu(os.path.join(base, ds.get("file")), values))
        datasets.append(entry)
    if not datasets:
        raise ValueError(f"{path}: no data sets")
    return {"datasets": datasets}


def main():
    args = sys.argv[1:]
    values = "--values" in args
    files = [a for a in args if a != "--values"]
    if not files:
        sys.exit("usage: read_vtu.py [--values] FILE.vtu|FILE.pvd...")
    result = {}
    try:
        for path in files:
            result[path] = read_pvd(path, values) if path.endswith(".pvd") else read_vtu(path, values)
    except Exception as e:  # report any failure as one line for the Rust test
        sys.exit(f"error: {type(e).__name__}: {e}")
    print(json.dumps(result, sort_keys=True))


main()
