# SPDX-License-Identifier: GPL-3.0-or-later
"""Neural-ABC for Blender: rigged bodies, sewing-pattern garments, physics drapes, poses and a trained
model's meshes, from the project's own environment.

The add-on imports only bpy, mathutils and the standard library. Every heavy step runs the project's
`nabc` command (its path is a preference) in a subprocess and imports the files it writes; see
`command.py` for how an operator runs one, and `runner.py` for the subprocess itself. The panel is in
3D View > Sidebar > Neural-ABC.
"""
from __future__ import annotations

import bpy

from . import ops_body, ops_drape, ops_export, ops_garment, ops_job, ops_model, ops_pose, panels, preferences, props

_MODULES = (props, preferences, ops_job, ops_body, ops_garment, ops_drape, ops_pose, ops_model, ops_export, panels)


def _classes():
    return [cls for module in _MODULES for cls in module.classes]


def register() -> None:
    for cls in _classes():
        bpy.utils.register_class(cls)
    props.register()


def unregister() -> None:
    from .command import CURRENT

    job = CURRENT["job"]
    if job is not None and job.running:
        job.cancel()
    props.unregister()
    for cls in reversed(_classes()):
        bpy.utils.unregister_class(cls)
