"""multigrasp.planning: the planning pipeline (cloud in, ranked collision-free grasps out).

``pipeline.py`` holds ``Planner`` as two stage lists (exploit, explore) over one per-plan
``context.PlanContext``; each stage is a module of ``stages/``; ``options.py`` declares the plan
options once; ``ranking.py`` holds exploit's named ranking terms; ``response.py`` builds the
HTTP body. The HTTP layer (``multigrasp.service``), the simulator (``multigrasp.sim``) and the
CLI all stand on this package; it imports neither of them. See docs/pipeline.md.
"""
