"""hdca-mujoco: hybrid dynamical cognitive agents (Aaron & Admoni 2010) on MuJoCo.

Layout:
  hdca_mj.suite      the office world as a dm-control suite (knows MuJoCo, knows no BDI)
  hdca_mj.agent      the HDCA agent (plain NumPy, knows no MuJoCo)
  hdca_mj.rollout    couples the two
"""
import os

# MuJoCo reads MUJOCO_GL once, at import: give headless machines a default before anything
# imports mujoco, and let the user's own setting win.
os.environ.setdefault("MUJOCO_GL", "egl")

__version__ = "0.1.0"
