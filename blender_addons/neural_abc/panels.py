"""The sidebar panel (3D View > Sidebar > Neural-ABC): Body, Garment, Drape, Pose, Model, Export."""
from __future__ import annotations

import bpy

from .command import CURRENT
from .props import PHENOTYPES

_LEVEL_ICONS = {"ERROR": "ERROR", "WARNING": "INFO", "INFO": "CHECKMARK"}


class _Sidebar:
    bl_space_type = "VIEW_3D"
    bl_region_type = "UI"
    bl_category = "Neural-ABC"


class NABC_PT_main(_Sidebar, bpy.types.Panel):
    bl_idname = "NABC_PT_main"
    bl_label = "Neural-ABC"

    def draw(self, context):
        layout = self.layout
        props = context.scene.neural_abc
        job = CURRENT["job"]
        if job is not None and job.running:
            box = layout.box()
            progress = job.progress
            text = f"{job.label}: {progress.text() if progress else 'running'}"
            if hasattr(box, "progress"):  # Blender >= 4.0
                box.progress(factor=progress.fraction if progress else 0.0, type="BAR", text=text)
            else:
                box.label(text=text, icon="SORTTIME")
            box.operator("neural_abc.cancel", icon="CANCEL")
        report = context.window_manager.neural_abc_report
        if report:
            level, _, message = report.partition(": ")
            layout.label(text=message, icon=_LEVEL_ICONS.get(level, "INFO"))
        layout.prop(props, "body_object")


class _Section(_Sidebar):
    bl_parent_id = "NABC_PT_main"


class NABC_PT_body(_Section, bpy.types.Panel):
    bl_label = "Body"

    def draw(self, context):
        p = context.scene.neural_abc.body
        col = self.layout.column(align=True)
        for name in PHENOTYPES:
            col.prop(p, name, slider=True)
        self.layout.prop(p, "identity")
        row = self.layout.row(align=True)
        row.operator("neural_abc.body_create", icon="ARMATURE_DATA")
        row.operator("neural_abc.body_read", text="", icon="IMPORT")


class NABC_PT_garment(_Section, bpy.types.Panel):
    bl_label = "Garment"

    def draw(self, context):
        layout = self.layout
        g = context.scene.neural_abc.garment
        layout.row().prop(g, "source", expand=True)
        if g.source == "FILE":
            layout.prop(g, "pattern_file")
        elif not g.programs:
            layout.operator("neural_abc.programs_load", icon="FILE_REFRESH")
        else:
            row = layout.row(align=True)
            row.prop_search(g, "program", g, "programs", text="")
            row.operator("neural_abc.programs_load", text="", icon="FILE_REFRESH")
            row.operator("neural_abc.design_reset", text="", icon="LOOP_BACK")
            col = layout.column(align=True)
            for field in g.fields:
                label = field.name.replace("_", " ")
                if field.kind in {"FLOAT", "INT"} and field.hi > field.lo:
                    label += f" ({field.lo:g} to {field.hi:g})"
                col.prop(field, f"value_{field.kind.lower()}", text=label)
                if g.show_docs and field.doc:
                    col.label(text=field.doc)
            layout.prop(g, "show_docs")
        layout.operator("neural_abc.garment_create", icon="MOD_CLOTH")
        if g.image is not None:
            if g.image.preview is None:
                g.image.preview_ensure()
            layout.label(text=g.garment_name or g.image.name)
            layout.template_icon(icon_value=g.image.preview.icon_id, scale=9.0)


class NABC_PT_drape(_Section, bpy.types.Panel):
    bl_label = "Drape"

    def draw(self, context):
        layout = self.layout
        props = context.scene.neural_abc
        name = props.garment.garment_name
        layout.label(text=f"Garment: {name}" if name else "Make a garment first", icon="MATCLOTH")
        layout.prop(props.drape, "poses")
        layout.prop(props.drape, "edge_length")
        layout.prop(props.drape, "keep_poses")
        layout.operator("neural_abc.drape", icon="PHYSICS")


class NABC_PT_pose(_Section, bpy.types.Panel):
    bl_label = "Pose"

    def draw(self, context):
        layout = self.layout
        p = context.scene.neural_abc.pose
        layout.row().prop(p, "source", expand=True)
        if p.source == "NAMED":
            row = layout.row(align=True)
            if p.poses:
                row.prop_search(p, "pose_name", p, "poses", text="")
            else:
                row.prop(p, "pose_name", text="")
            row.operator("neural_abc.poses_load", text="", icon="FILE_REFRESH")
        else:
            layout.prop(p, "bvh_file")
            row = layout.row()
            row.prop(p, "fps")
            row.prop(p, "ground")
            layout.prop(p, "set_scene_range")
        layout.operator("neural_abc.pose_apply", icon="POSE_HLT")


class NABC_PT_model(_Section, bpy.types.Panel):
    bl_label = "Model"
    bl_options = frozenset({"DEFAULT_CLOSED"})

    def draw(self, context):
        layout = self.layout
        m = context.scene.neural_abc.model
        row = layout.row(align=True)
        row.prop(m, "model_dir", text="")
        row.operator("neural_abc.model_load", text="", icon="FILE_REFRESH")
        if not m.model_info:
            layout.label(text="Load a model folder (empty: the shipped one)", icon="INFO")
            return
        layout.row().prop(m, "mode", expand=True)
        col = layout.column(align=True)
        col.prop(m, "identity_a")
        col.prop(m, "garment_a")
        if m.mode != "GENERATE":
            col.prop(m, "identity_b")
            col.prop(m, "garment_b")
        layout.prop(m, "shape_from_body")
        layout.prop(m, "pose_a")
        if m.mode == "GENERATE":
            layout.prop(m, "count")
        elif m.mode == "INTERPOLATE":
            layout.prop(m, "space")
            layout.prop(m, "steps")
        else:
            row = layout.row(align=True)
            for space in ("identity", "clothing", "shape", "pose"):
                row.prop(m, f"swap_{space}", toggle=True)
        layout.prop(m, "json_a")
        if m.mode != "GENERATE":
            layout.prop(m, "json_b")
        row = layout.row()
        row.prop(m, "resolution")
        row.prop(m, "seed")
        layout.prop(m, "spacing")
        layout.operator("neural_abc.model_run", icon="OUTLINER_OB_MESH")


class NABC_PT_export(_Section, bpy.types.Panel):
    bl_label = "Export"

    def draw(self, context):
        layout = self.layout
        e = context.scene.neural_abc.export
        layout.row().prop(e, "format", expand=True)
        layout.prop(e, "filepath")
        layout.operator("neural_abc.export", icon="EXPORT")


classes = (NABC_PT_main, NABC_PT_body, NABC_PT_garment, NABC_PT_drape, NABC_PT_pose, NABC_PT_model, NABC_PT_export)
