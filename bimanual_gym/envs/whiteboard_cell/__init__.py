"""The parts of 003's whiteboard workcell, one module per idea; the tasks that compose them are
in :mod:`bimanual_gym.envs.whiteboard`.

* :mod:`.scene` — geometry, frames, start postures, the MuJoCo bodies, ghost and cameras;
* :mod:`.tool_wrench` — the eraser's F/T reading after gravity compensation;
* :mod:`.magnets` — the weld holding the board and its detachment (MuJoCo state only);
* :mod:`.ink` — the pattern's cells and the wiping rule;
* :mod:`.reward` — the reward terms.
"""
