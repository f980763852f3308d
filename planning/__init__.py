"""multigrasp.planning: the planning pipeline (cloud in, ranked collision-free grasps out).

The HTTP layer (``multigrasp.service``), the simulator (``multigrasp.sim``) and the CLI all
stand on this package; it imports neither of them. See docs/design.md.
"""
