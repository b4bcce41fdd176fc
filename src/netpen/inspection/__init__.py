"""The inspection payload: what the ROV's camera computer does with the images.

It sits on the vehicle's side of the boundary, next to the brain: it sees the camera's
images, the sensor messages and the brain's telemetry (its navigation), never the
simulator's truth (tests/test_boundary.py holds it to the brain's import rules).

- :mod:`netpen.inspection.payload` -- the payload: triggers frames along the net, runs the
  hole detector, keeps the along-net odometry and every DVL hit;
- :mod:`netpen.inspection.netmap` -- the net-fixed chart (arc, depth) from the brain's
  navigation and lap closure, and the findings merged over frames;
- :mod:`netpen.inspection.shape` -- the net's shape (radius vs azimuth and depth) from the
  DVL hits of an inspection, and its deformation.
"""
