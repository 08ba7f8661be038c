"""Execution in simulation: a problem becomes a MuJoCo scene, a plan runs as skills, goals are checked physically.

Importing this package imports neither mujoco nor dm_control (its modules do), but it sets
`MUJOCO_GL=egl`, headless rendering, unless `MUJOCO_GL` is set: mujoco and dm_control read it
when first imported.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
