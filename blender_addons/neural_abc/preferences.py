"""The add-on's preferences: where the project's `nabc` command is, and where its files go."""
import os
import tempfile

import bpy
from bpy.props import StringProperty

ADDON_ID = __package__  # "bl_ext.<repository>.neural_abc" once installed as an extension


class NABC_Preferences(bpy.types.AddonPreferences):
    bl_idname = ADDON_ID

    nabc_path: StringProperty(
        name="nabc command", subtype="FILE_PATH", default="",
        description="The project's nabc program in its own Python environment (e.g. <project>/.venv/bin/nabc); "
                    "empty: `nabc` on PATH")
    work_dir: StringProperty(
        name="Work folder", subtype="DIR_PATH", default="",
        description="Folder for the files the nabc commands write (one sub-folder per run); "
                    "empty: neural_abc in the system's temporary folder")

    def draw(self, context):
        layout = self.layout
        layout.prop(self, "nabc_path")
        layout.prop(self, "work_dir")
        layout.operator("neural_abc.check_nabc", icon="CHECKMARK")


def get(context=None) -> NABC_Preferences:
    context = context or bpy.context
    return context.preferences.addons[ADDON_ID].preferences


def nabc_setting(context=None) -> str:
    """The nabc path as set (blend-relative '//' paths made absolute)."""
    path = get(context).nabc_path
    return bpy.path.abspath(path) if path else ""


def work_root(context=None) -> str:
    """The work folder (created)."""
    path = get(context).work_dir
    root = bpy.path.abspath(path) if path else os.path.join(tempfile.gettempdir(), "neural_abc")
    root = os.path.abspath(root)
    os.makedirs(root, exist_ok=True)
    return root


classes = (NABC_Preferences,)
