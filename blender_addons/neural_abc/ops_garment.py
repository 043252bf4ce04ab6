"""Garment: a program's design made to the body, or a pattern file (`nabc blender garment`), and its
flat pattern picture."""
from __future__ import annotations

import json
import os

import bpy

from . import scene_io
from .command import (NabcCommand, QuickOperator, body_json_for, job_folder, parse_json_output, run_quick,
                      target_armature)
from .props import reset_design
from .runner import NabcError

PATTERN_IMAGE = "NABC Pattern"


def load_programs(context) -> int:
    """Fill the program list from `nabc blender programs`; returns the number of programs."""
    data = parse_json_output(run_quick(context, ["blender", "programs"], "Load programs"), "the garment programs")
    if not isinstance(data, dict) or not data:
        raise NabcError("nabc blender programs printed no programs")
    g = context.scene.neural_abc.garment
    g.programs.clear()
    for name, fields in data.items():
        item = g.programs.add()
        item.name, item.fields_json = name, json.dumps(fields)
    if g.program not in data:
        g.program = next(iter(data))  # its update fills the fields
    elif g.fields_program != g.program:
        reset_design(g)
    return len(data)


class NABC_OT_programs_load(QuickOperator, bpy.types.Operator):
    bl_idname = "neural_abc.programs_load"
    bl_label = "Load Programs"
    bl_description = "Ask nabc for its garment programs and their design fields"

    def act(self, context) -> str:
        return f"{load_programs(context)} garment programs"


class NABC_OT_design_reset(QuickOperator, bpy.types.Operator):
    bl_idname = "neural_abc.design_reset"
    bl_label = "Reset Design"
    bl_description = "The program's design fields at their defaults"
    bl_options = frozenset({"REGISTER", "UNDO"})

    def act(self, context) -> str:
        g = context.scene.neural_abc.garment
        if not reset_design(g):
            raise NabcError("unknown program: load the programs first")
        return f"design of '{g.program}' reset"


class NABC_OT_garment_create(NabcCommand, bpy.types.Operator):
    bl_idname = "neural_abc.garment_create"
    bl_label = "Make Garment"
    bl_description = "A sewing pattern made to the body's measurements (or read from the file), with its picture"

    def prepare(self, context):
        g = context.scene.neural_abc.garment
        arm = target_armature(context)
        if g.source == "FILE":
            path = os.path.abspath(bpy.path.abspath(g.pattern_file)) if g.pattern_file else ""
            if not path:
                raise NabcError("choose a pattern file (GarmentCode or neural-abc pattern JSON)")
            if not os.path.isfile(path):
                raise NabcError(f"pattern file not found: {path}")
            source = ["--pattern", path]
        else:
            if not g.programs or g.program not in g.programs:
                load_programs(context)
            if g.program not in g.programs:
                raise NabcError(f"unknown garment program '{g.program}'; programs: {', '.join(g.programs.keys())}")
            if g.fields_program != g.program:
                reset_design(g)
            source = ["--program", g.program, "--design", json.dumps(g.design())]
        work = job_folder(context, "garment")
        return ["blender", "garment", work, "--body", body_json_for(arm, work), *source], work

    def finish(self, context, work, job):
        g = context.scene.neural_abc.garment
        garment_json = os.path.join(work, "garment.json")
        info = scene_io.read_json(garment_json, "garment file")
        g.image = scene_io.load_image(os.path.join(work, "pattern.png"), PATTERN_IMAGE)
        g.garment_json = garment_json
        g.garment_name = str(info.get("name", "garment"))
        return f"Garment '{g.garment_name}' ready (pattern picture '{PATTERN_IMAGE}'): Drape puts it on the body"


classes = (NABC_OT_programs_load, NABC_OT_design_reset, NABC_OT_garment_create)
