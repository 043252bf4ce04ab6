"""Jobs: check the nabc command, cancel the running one."""
from __future__ import annotations

import bpy

from .command import CURRENT, QuickOperator, run_quick
from .runner import NabcError


class NABC_OT_check_nabc(QuickOperator, bpy.types.Operator):
    bl_idname = "neural_abc.check_nabc"
    bl_label = "Check nabc"
    bl_description = "Run the nabc command once to check that it is the project's and has the Blender commands"

    def act(self, context) -> str:
        if "dress" not in run_quick(context, ["blender", "--help"], "Check nabc"):
            raise NabcError("this nabc has no `blender dress` command: update the project")
        return "nabc is ready"


class NABC_OT_cancel(bpy.types.Operator):
    bl_idname = "neural_abc.cancel"
    bl_label = "Cancel"
    bl_description = "End the running nabc command (and its worker processes)"
    bl_options = frozenset({"REGISTER"})

    @classmethod
    def poll(cls, context):
        job = CURRENT["job"]
        return job is not None and job.running

    def execute(self, context):
        CURRENT["job"].cancel()
        return {"FINISHED"}


classes = (NABC_OT_check_nabc, NABC_OT_cancel)
