"""Makes the OpenSim-written test files of myostim-host's `opensim` module.

Run with OpenSim's Python package (PyPI `opensim`, 4.6 was used):

    python3 -m venv venv && venv/bin/pip install opensim numpy
    venv/bin/python make_id_sto.py            # in this folder

It builds a one-joint model (a 4 kg shank, 0.4 m to its centre of mass, on a pin
"knee" with one coordinate `knee_angle` in the sagittal plane), writes a 1 s motion of
that coordinate (a 1 Hz sine of 30 degrees amplitude around 45 degrees, 101 rows, in
degrees) as `knee_swing.mot` with OpenSim's STOFileAdapter, and runs OpenSim's
InverseDynamicsTool on it, which writes `knee_swing_id.sto` (the knee moment, N·m).
Nothing of these files is edited afterwards.
"""

import math
import os

import opensim as osim

here = os.path.dirname(os.path.abspath(__file__))

model = osim.Model()
model.setName("one_joint_knee")
model.setGravity(osim.Vec3(0, -9.80665, 0))
shank = osim.Body("shank", 4.0, osim.Vec3(0, -0.4, 0), osim.Inertia(0.1, 0.01, 0.1))
model.addBody(shank)
knee = osim.PinJoint(
    "knee", model.getGround(), osim.Vec3(0), osim.Vec3(0), shank, osim.Vec3(0), osim.Vec3(0)
)
knee.updCoordinate().setName("knee_angle")
model.addJoint(knee)
model.finalizeConnections()
model_path = os.path.join(here, "one_joint_knee.osim")
model.printToXML(model_path)

# The motion, in degrees (inDegrees=yes), as OpenSim's own adapter writes it.
times = [i / 100 for i in range(101)]
table = osim.TimeSeriesTable()
table.setColumnLabels(["knee_angle"])
for t in times:
    row = osim.RowVector(1, 45.0 + 30.0 * math.sin(2 * math.pi * t))
    table.appendRow(t, row)
table.addTableMetaDataString("inDegrees", "yes")
table.addTableMetaDataString("name", "knee_swing")
mot_path = os.path.join(here, "knee_swing.mot")
osim.STOFileAdapter.write(table, mot_path)

tool = osim.InverseDynamicsTool()
tool.setModel(model)
tool.setCoordinatesFileName(mot_path)
tool.setStartTime(0.0)
tool.setEndTime(1.0)
tool.setLowpassCutoffFrequency(-1)  # no filtering
tool.setResultsDir(here)
tool.setOutputGenForceFileName("knee_swing_id.sto")
tool.run()
os.remove(model_path)
print("OpenSim", osim.GetVersionAndDate())
