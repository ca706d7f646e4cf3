"""OpenSim's own tools on a solve's outputs (`--export trc,osim`, best with
`--markers-sensors`): the Scale tool scales model.osim's limbs from the
virtual markers of markers.trc (marker-pair measurements; a model that
already has the calibrated lengths scales by 1), and the Inverse
Kinematics tool tracks markers.trc with the model; prints the scale
factors and IK's marker errors. Needs the `opensim` package (PyPI).

    python scripts/opensim_workflow.py DIR [--end SECONDS]
"""

import argparse
import os

import numpy as np
import opensim as osim

LIMBS = {"l_thigh": ("l_hip", "l_knee"), "l_calf": ("l_knee", "l_ankle"), "r_thigh": ("r_hip", "r_knee"),
         "r_calf": ("r_knee", "r_ankle"), "l_upperarm": ("l_shoulder", "l_elbow"), "l_forearm": ("l_elbow", "l_wrist"),
         "r_upperarm": ("r_shoulder", "r_elbow"), "r_forearm": ("r_elbow", "r_wrist")}


def scale(end):
    tool = osim.ScaleTool()
    tool.setName("scaled")
    tool.getGenericModelMaker().setModelFileName("model.osim")
    ms = tool.getModelScaler()
    ms.setApply(True)
    order = osim.ArrayStr()
    order.append("measurements")
    ms.setScalingOrder(order)
    generic = osim.Model("model.osim")
    markers = {generic.getMarkerSet().get(i).getName() for i in range(generic.getMarkerSet().getSize())}
    for body, (a, b) in LIMBS.items():
        if a not in markers or b not in markers:
            continue
        m = osim.Measurement()
        m.setName(body)
        m.setApply(True)
        m.getMarkerPairSet().cloneAndAppend(osim.MarkerPair(a, b))
        bs = osim.BodyScale()
        bs.setName(body)
        axes = osim.ArrayStr()
        for x in "XYZ":
            axes.append(x)
        bs.setAxisNames(axes)
        m.getBodyScaleSet().cloneAndAppend(bs)
        ms.getMeasurementSet().cloneAndAppend(m)
    ms.setMarkerFileName("markers.trc")
    times = osim.ArrayDouble()
    times.append(0.0)
    times.append(end)
    ms.setTimeRange(times)
    ms.setOutputModelFileName("scaled.osim")
    tool.getMarkerPlacer().setApply(False)
    tool.run()
    model = osim.Model("scaled.osim")
    state = model.initSystem()
    for body, (a, b) in LIMBS.items():
        if a in markers and b in markers:
            # the scaled distance between the two markers at the default pose
            pa = model.getMarkerSet().get(a).getLocationInGround(state)
            pb = model.getMarkerSet().get(b).getLocationInGround(state)
            print(f"scaled {body}: {a}-{b} {np.linalg.norm([pa.get(i) - pb.get(i) for i in range(3)]) * 1e3:.3f} mm")


def inverse_kinematics(end):
    model = osim.Model("model.osim")
    model.initSystem()
    tool = osim.InverseKinematicsTool()
    tool.setModel(model)
    tool.setMarkerDataFileName("markers.trc")
    tool.setStartTime(0.0)
    tool.setEndTime(end)
    tool.setOutputMotionFileName("ik.mot")
    tool.set_report_errors(True)
    tool.setResultsDir(".")
    tasks = osim.IKTaskSet()
    for i in range(model.getMarkerSet().getSize()):
        t = osim.IKMarkerTask()
        t.setName(model.getMarkerSet().get(i).getName())
        t.setWeight(1.0)
        tasks.cloneAndAppend(t)
    tool.set_IKTaskSet(tasks)
    tool.run()
    e = osim.TimeSeriesTable("_ik_marker_errors.sto")
    rms = e.getDependentColumn("marker_error_RMS").to_numpy()
    worst = e.getDependentColumn("marker_error_max").to_numpy()
    print(f"IK: {e.getNumRows()} frames, marker error rms median {np.median(rms) * 1e3:.2f} mm, "
          f"largest rms {rms.max() * 1e3:.2f} mm, largest marker error {worst.max() * 1e3:.2f} mm")


def main():
    p = argparse.ArgumentParser()
    p.add_argument("dir")
    p.add_argument("--end", type=float, default=None, help="last time (s) used (default: the whole take)")
    a = p.parse_args()
    os.chdir(a.dir)
    end = a.end if a.end is not None else osim.TimeSeriesTableVec3("markers.trc").getIndependentColumn()[-1]
    scale(end)
    inverse_kinematics(end)


main()
