#!/usr/bin/env python3
"""Checks a run's kmps.xdmf the way ParaView reads it.

    check_xdmf.py RUN_DIR [RUN_DIR ...]              XML + every referenced dataset read back with h5py
    pvpython check_xdmf.py --paraview RUN_DIR ...    the same, then ParaView's own XDMF reader (Xdmf3ReaderS)

For every time step: the particles grid (one vertex cell per particle) and, where the frame has a surface, the
surface grid (triangles in 3D, segments in 2D) with its vertex count, cell count and in-range indices; ParaView
must see the same time steps and the same point and cell counts. Exit code 1 on any mismatch.
"""
import os
import sys
import xml.etree.ElementTree as ET

try:
    import h5py
    import numpy as np
except ImportError as e:
    sys.exit("check_xdmf.py needs numpy and h5py (Debian: python3-numpy python3-h5py; run it with /usr/bin/python3): %s" % e)


def fail(msg):
    print("check_xdmf: FAIL: " + msg)
    sys.exit(1)


def read_item(run, item):
    dims = [int(v) for v in item.get("Dimensions").split()]
    file, path = item.text.strip().split(":", 1)
    with h5py.File(os.path.join(run, file), "r") as h5:
        if path not in h5:
            fail("%s: no dataset %s" % (file, path))
        data = h5[path][()]
    if list(data.shape) != dims and not (len(dims) == 1 and data.shape == (dims[0],)):
        fail("%s:%s has shape %s, the XDMF says %s" % (file, path, data.shape, dims))
    return data


def check_xml(run):
    """Returns [(time, {grid name: (points, cells)})] from the XDMF and the HDF5 files it names."""
    root = ET.parse(os.path.join(run, "kmps.xdmf")).getroot()
    temporal = root.find("Domain/Grid")
    if temporal is None or temporal.get("CollectionType") != "Temporal":
        fail("no temporal collection")
    frames = sorted(f for f in os.listdir(os.path.join(run, "frames")) if f.endswith(".h5"))
    steps = []
    for frame in temporal.findall("Grid"):
        time = float(frame.find("Time").get("Value"))
        grids = {}
        for grid in frame.findall("Grid"):
            name = grid.get("Name")
            x = read_item(run, grid.find("Geometry/DataItem"))
            topo = grid.find("Topology")
            conn = read_item(run, topo.find("DataItem"))
            ncells = int(topo.get("NumberOfElements"))
            if conn.shape[0] != ncells:
                fail("%s at t=%g: %d cells listed, %d in the data" % (name, time, ncells, conn.shape[0]))
            if conn.size and (conn.min() < 0 or conn.max() >= x.shape[0]):
                fail("%s at t=%g: connectivity out of range" % (name, time))
            for attr in grid.findall("Attribute"):
                a = read_item(run, attr.find("DataItem"))
                if a.shape[0] != x.shape[0]:
                    fail("%s at t=%g: attribute %s has %d rows for %d points" % (name, time, attr.get("Name"), a.shape[0], x.shape[0]))
            if name == "surface":
                expect = "Triangle" if conn.shape[1] == 3 else "Polyline"
                if topo.get("TopologyType") != expect:
                    fail("surface at t=%g: topology %s" % (time, topo.get("TopologyType")))
            grids[name] = (x.shape[0], ncells)
        if "particles" not in grids:
            fail("no particles grid at t=%g" % time)
        steps.append((time, grids))
    if len(steps) != len(frames):
        fail("%d time steps in the XDMF, %d frame files" % (len(steps), len(frames)))
    if not any("surface" in g for _, g in steps):
        fail("no time step has a surface")
    return steps


def check_paraview(run, steps):
    from paraview import servermanager
    from paraview.simple import Xdmf3ReaderS
    import vtk

    reader = Xdmf3ReaderS(FileName=[os.path.join(run, "kmps.xdmf")])
    times = list(reader.TimestepValues)
    if len(times) != len(steps) or any(abs(a - b) > 1e-9 for a, (b, _) in zip(times, steps)):
        fail("ParaView sees times %s, the XDMF has %s" % (times, [t for t, _ in steps]))
    for time, grids in steps:
        reader.UpdatePipeline(time)
        data = servermanager.Fetch(reader)
        seen = []
        it = data.NewIterator()
        it.InitTraversal()
        while not it.IsDoneWithTraversal():
            block = it.GetCurrentDataObject()
            seen.append((block.GetNumberOfPoints(), block.GetNumberOfCells(),
                         block.GetCellType(0) if block.GetNumberOfCells() else -1))
            it.GoToNextItem()
        want = [grids["particles"]] + ([grids["surface"]] if "surface" in grids else [])
        if [s[:2] for s in seen] != want:
            fail("t=%g: ParaView reads blocks (points, cells) %s, the files hold %s" % (time, seen, want))
        if "surface" in grids and seen[1][2] not in (vtk.VTK_TRIANGLE, vtk.VTK_LINE, vtk.VTK_POLY_LINE):
            fail("t=%g: the surface's cells are of VTK type %d" % (time, seen[1][2]))
    return len(times)


def main():
    args = sys.argv[1:]
    paraview = "--paraview" in args
    runs = [a for a in args if a != "--paraview"]
    if not runs:
        sys.exit(__doc__)
    for run in runs:
        steps = check_xml(run)
        msg = "%s: %d time steps, XML and datasets consistent" % (run, len(steps))
        if paraview:
            check_paraview(run, steps)
            msg += "; ParaView's Xdmf3ReaderS reads the same particles and surface"
        print("check_xdmf: " + msg)


if __name__ == "__main__":
    main()
