"""Behaviour cloning from our own LeRobot datasets (``bimanual-gym train`` / ``evaluate``).

``data``: demonstrations read through lerobot's ``LeRobotDataset``; ``policies``: our MLP
baseline and LeRobot's ACT; ``evaluate``: seeded rollouts, Wilson intervals, results tables;
``train``: the one command. Needs the ``lerobot`` extra (torch comes with it); imported lazily.
"""
