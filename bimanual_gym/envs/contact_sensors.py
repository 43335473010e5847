"""Native MuJoCo contact sensors of the tasks' props: one "found" slot, read without a contact
loop in Python."""

from __future__ import annotations

import mujoco


def add_contact_sensor(spec: mujoco.MjSpec, name: str, geom: str, other: str | None) -> None:
    """A native contact sensor ``contact/<name>`` counting contacts of ``geom`` with ``other``
    (any geom when None): MuJoCo's "found" data, no reduction, one slot."""
    spec.add_sensor(
        name=f"contact/{name}",
        type=mujoco.mjtSensor.mjSENS_CONTACT,
        objtype=mujoco.mjtObj.mjOBJ_GEOM,
        objname=geom,
        reftype=mujoco.mjtObj.mjOBJ_GEOM if other else mujoco.mjtObj.mjOBJ_UNKNOWN,
        refname=other or "",
        intprm=[1, 0, 1],  # data="found", no reduction, num=1
    )


def contact_sensor_adr(model: mujoco.MjModel, name: str) -> int:
    """Address in ``sensordata`` of the contact sensor ``contact/<name>``."""
    return int(model.sensor(f"contact/{name}").adr[0])
