"""multigrasp: grasp planning for multi-finger hands from one partial-view point cloud.

The package is assembled from the repository's top-level folders (see pyproject's
``package-dir``): ``hands/`` is ``multigrasp.hands``, ``service/`` is ``multigrasp.service``, ...
"""

__version__ = "0.1.0"
