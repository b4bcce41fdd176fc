"""The brain: the GNC stack that would run on the real ROV.

It sees only :mod:`netpen.messages` and shared configuration
(:mod:`netpen.vehicle_config`, :mod:`netpen.dvl_geometry`) and emits
thruster commands. It must never import :mod:`netpen.world` or
:mod:`netpen.sim` (enforced by tests/test_boundary.py).
"""
