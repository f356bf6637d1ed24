"""Read cemdem's VTK export with meshio (PyPI) and report what a ParaView/OVITO user gets."""
import glob
import json
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np

root = sys.argv[1]
frames = sorted(glob.glob(root + "/frame_*.vtu"))
last = meshio.read(frames[-1])
contacts = meshio.read(frames[-1].replace("frame_", "contacts_"))
cell = meshio.read(frames[-1].replace("frame_", "cell_"))
stress = last.point_data["stress"].reshape(-1, 3, 3)
pressure = np.trace(stress, axis1=1, axis2=2) / 3.0
lines = contacts.cells_dict.get("line", np.zeros((0, 2)))
edges = cell.points[cell.cells_dict["line"]]
# corners lo + H s with bit k of the corner's index = s_k: the edge vectors a, b, c
edge_vectors = cell.points[[1, 2, 4]] - cell.points[0]
grain_volume = 4.0 / 3.0 * np.pi * last.point_data["radius"] ** 3
def pvd(name):
    return [d.attrib for d in ET.parse(root + "/" + name).getroot().iter("DataSet")]
print(json.dumps({
    "frames": len(frames),
    "points": len(last.points),
    "point_data": sorted(last.point_data),
    "point_shapes": {k: list(v.shape) for k, v in last.point_data.items()},
    "cells": {c.type: len(c.data) for c in last.cells},
    "min_radius": float(last.point_data["radius"].min()),
    "grain_pressure_is_stress_trace": bool(np.allclose(pressure, last.point_data["grain_pressure"], rtol=1e-12, atol=0)),
    "mean_grain_pressure": float(pressure.mean()),
    "pack_pressure_from_grains": float((pressure * grain_volume).sum() / abs(np.linalg.det(edge_vectors))),
    "field_data": sorted(last.field_data),
    "contact_lines": int(len(lines)),
    "contact_cell_data": sorted(contacts.cell_data),
    "periodic_half_lines": int(sum(int(x) for x in contacts.cell_data["periodic"][0])),
    "cell_edges": int(len(edges)),
    "cell_edge_lengths": sorted(set(round(float(np.linalg.norm(e[1] - e[0])), 12) for e in edges)),
    "grains_inside_cell": bool(np.all((lambda s: (s >= -1e-9) & (s <= 1 + 1e-9))(np.linalg.solve(edge_vectors.T, (last.points - cell.points[0]).T)))),
    "pvd_datasets": len(pvd("trajectory.pvd")),
    "stage_end_datasets": len(pvd("stage_ends.pvd")),
}))
