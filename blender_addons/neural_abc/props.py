"""The panel's settings, stored in the scene (`scene.neural_abc`), one group per section, and the
last report on the window manager (`window_manager.neural_abc_report`).

No `from __future__ import annotations` in the modules that declare properties (this one,
preferences, ops_export): Blender reads class annotations as the property definitions, so they stay
objects rather than postponed strings, whichever Blender release (4.2 on) evaluates them."""
import json

import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty,
                       StringProperty)

PHENOTYPES = ("gender", "age", "muscle", "weight", "height", "proportions")
SPACES = ("identity", "clothing", "shape", "pose")

# Blender keeps only pointers to the strings of dynamic enum items: the lists must outlive the call.
_ENUM_CACHE: dict[str, list] = {}


def _cached_items(key: str, build) -> list:
    if key not in _ENUM_CACHE:
        if len(_ENUM_CACHE) > 256:
            _ENUM_CACHE.clear()
        _ENUM_CACHE[key] = build()
    return _ENUM_CACHE[key]


# --- body ----------------------------------------------------------------------------------------

def _phenotype(name: str, doc: str) -> FloatProperty:
    return FloatProperty(name=name.capitalize(), default=0.5, min=0.0, max=1.0, subtype="FACTOR", description=doc)


class NABC_BodyProps(bpy.types.PropertyGroup):
    gender: _phenotype("gender", "0 = female, 1 = male")
    age: _phenotype("age", "0 = newborn, 0.5 = young adult, 1 = old")
    muscle: _phenotype("muscle", "muscle mass")
    weight: _phenotype("weight", "body fat and mass")
    height: _phenotype("height", "stature")
    proportions: _phenotype("proportions", "body proportions (0 = uncommon, 1 = idealised)")
    identity: StringProperty(
        name="Identity", default="",
        description="Head and face changes as 'label=value,...' with values in [-1, 1], "
                    "e.g. 'nose-point-width-incr=0.5,chin-jaw-drop-incr=-0.3'")


# --- garment -------------------------------------------------------------------------------------

def _choice_items(self, context):
    return _cached_items("choices:" + self.choices_json,
                         lambda: [(json.dumps(c), str(c), "") for c in json.loads(self.choices_json or "[]")])


def _clamp(self, context):
    # a field's range is data from the program, so it cannot be the property's own min/max
    if self.kind == "FLOAT" and self.hi > self.lo and not self.lo <= self.value_float <= self.hi:
        self.value_float = min(max(self.value_float, self.lo), self.hi)
    if self.kind == "INT" and self.hi > self.lo and not self.lo <= self.value_int <= self.hi:
        self.value_int = int(min(max(self.value_int, self.lo), self.hi))


class NABC_DesignField(bpy.types.PropertyGroup):
    """One design field of a garment program (its `name` is the field)."""

    kind: EnumProperty(items=[(k, k.title(), "") for k in ("FLOAT", "INT", "BOOL", "CHOICE", "STRING")])
    doc: StringProperty()
    lo: FloatProperty()
    hi: FloatProperty()
    choices_json: StringProperty(default="[]")
    value_float: FloatProperty(name="Value", update=_clamp, precision=3)
    value_int: IntProperty(name="Value", update=_clamp)
    value_bool: BoolProperty(name="Value")
    value_string: StringProperty(name="Value")
    value_choice: EnumProperty(name="Value", items=_choice_items)

    def value(self):
        if self.kind == "CHOICE":
            return json.loads(self.value_choice)
        # float properties are 32-bit: 0.6 reads back as 0.6000000238, past a range's end of 0.6
        return {"FLOAT": float(f"{self.value_float:.6g}"), "INT": self.value_int, "BOOL": self.value_bool,
                "STRING": self.value_string}[self.kind]

    def set_from_spec(self, spec: dict) -> None:
        """Kind, range and default from a `nabc blender programs` field: {default, lo, hi | choices, doc}."""
        default, choices = spec.get("default"), spec.get("choices")
        self.doc = str(spec.get("doc", ""))
        if choices is not None and all(isinstance(c, bool) for c in choices):
            self.kind, self.value_bool = "BOOL", bool(default)
        elif choices is not None:
            self.kind, self.choices_json = "CHOICE", json.dumps(list(choices))
            self.value_choice = json.dumps(default if default in choices else choices[0])
        elif isinstance(default, bool):
            self.kind, self.value_bool = "BOOL", default
        elif isinstance(default, (int, float)):
            is_int = all(isinstance(spec.get(k, 0), int) and not isinstance(spec.get(k, 0), bool)
                         for k in ("default", "lo", "hi"))
            self.lo, self.hi = float(spec.get("lo", 0.0)), float(spec.get("hi", 0.0))
            self.kind = "INT" if is_int else "FLOAT"
            if is_int:
                self.value_int = int(default)
            else:
                self.value_float = float(default)
        else:
            self.kind, self.value_string = "STRING", "" if default is None else str(default)


class NABC_Program(bpy.types.PropertyGroup):
    """A garment program (`name`) and its fields as `nabc blender programs` printed them."""

    fields_json: StringProperty(default="{}")


class NABC_Named(bpy.types.PropertyGroup):
    """A name in a list the nabc command gave (poses)."""


def _program_changed(self, context):
    reset_design(self)


def reset_design(garment: "NABC_GarmentProps") -> bool:
    """The design fields of the chosen program at their defaults; False if the program is unknown."""
    garment.fields.clear()
    program = garment.programs.get(garment.program)
    garment.fields_program = program.name if program else ""
    if program is None:
        return False
    for name, spec in json.loads(program.fields_json).items():
        field = garment.fields.add()
        field.name = name
        field.set_from_spec(spec)
    return True


class NABC_GarmentProps(bpy.types.PropertyGroup):
    source: EnumProperty(name="Source", items=[
        ("PROGRAM", "Program", "A garment program with its design fields, made to the body's measurements"),
        ("FILE", "Pattern file", "A GarmentCode or neural-abc pattern JSON file")], default="PROGRAM")
    programs: CollectionProperty(type=NABC_Program)
    program: StringProperty(name="Program", default="tshirt", update=_program_changed,
                            description="The garment program (Load programs fills the list)")
    fields: CollectionProperty(type=NABC_DesignField)
    fields_program: StringProperty(description="The program whose fields `fields` holds")
    show_docs: BoolProperty(name="Field help", default=False, description="Show what each design field means")
    pattern_file: StringProperty(name="Pattern", subtype="FILE_PATH", default="",
                                 description="A GarmentCode (specification.json) or neural-abc pattern.json file")
    garment_json: StringProperty(name="Garment file", subtype="FILE_PATH", default="",
                                 description="garment.json of the current garment (what Drape uses)")
    garment_name: StringProperty(name="Garment", default="")
    image: PointerProperty(type=bpy.types.Image, name="Pattern picture")

    def design(self) -> dict:
        return {f.name: f.value() for f in self.fields}


# --- drape, pose, model, export -------------------------------------------------------------------

class NABC_DrapeProps(bpy.types.PropertyGroup):
    poses: StringProperty(name="Poses", default="walk",
                          description="Named poses the drape is posed into, comma-separated (the result's animation)")
    edge_length: FloatProperty(name="Edge length", default=0.015, min=0.005, max=0.2, unit="LENGTH", precision=3,
                               description="Cloth mesh edge length: coarser is faster, finer drapes better")
    keep_poses: BoolProperty(name="Keep poses", default=True,
                             description="Give the body the drape's poses as its action (when it has none)")


class NABC_PoseProps(bpy.types.PropertyGroup):
    source: EnumProperty(name="Source", items=[("NAMED", "Named pose", "A pose of the project"),
                                               ("BVH", "BVH clip", "A motion capture clip, retargeted")],
                         default="NAMED")
    poses: CollectionProperty(type=NABC_Named)
    pose_name: StringProperty(name="Pose", default="t_pose", description="A named pose (Load poses fills the list)")
    bvh_file: StringProperty(name="BVH", subtype="FILE_PATH", default="",
                             description="A BVH clip with CMU or Mixamo joint names")
    fps: FloatProperty(name="Frame rate", default=0.0, min=0.0, max=240.0,
                       description="Resample the clip to this rate (0: the clip's own)")
    ground: BoolProperty(name="Ground", default=False, description="Put the lowest foot on the ground in every frame")
    set_scene_range: BoolProperty(name="Scene range", default=True,
                                  description="Set the scene's frame rate and range to the clip")


def _model_items(key: str):
    def items(self, context):
        try:
            names = json.loads(self.model_info or "{}").get(key, [])
        except json.JSONDecodeError:
            names = []
        extra = [("mean", "Mean", "the mean code"), ("random", "Random", "a random code (by the seed)")]
        return _cached_items(f"{key}:{self.model_info}",
                             lambda: [(n, n, f"training {key[:-1]} {i}") for i, n in enumerate(names)] + extra)
    return items


class NABC_ModelProps(bpy.types.PropertyGroup):
    model_dir: StringProperty(name="Model", subtype="DIR_PATH", default="",
                              description="A trained model folder (model.safetensors + model.json); empty: the "
                                          "project's shipped checkpoint")
    model_info: StringProperty(default="")
    mode: EnumProperty(name="Mode", items=[
        ("GENERATE", "Generate", "Clothed bodies from sample A"),
        ("INTERPOLATE", "Interpolate", "Walk one space from sample A to sample B"),
        ("SWAP", "Swap", "Sample A with some of sample B's codes")], default="GENERATE")
    identity_a: EnumProperty(name="Identity A", items=_model_items("identities"))
    garment_a: EnumProperty(name="Garment A", items=_model_items("garments"))
    identity_b: EnumProperty(name="Identity B", items=_model_items("identities"))
    garment_b: EnumProperty(name="Garment B", items=_model_items("garments"))
    shape_from_body: BoolProperty(name="Shape from Body", default=False,
                                  description="Sample A's shape from the Body section's phenotype sliders")
    pose_a: StringProperty(name="Pose A", default="", description="A named pose for sample A (empty: rest pose)")
    json_a: StringProperty(name="Sample A JSON", default="",
                           description="Overrides the choices above, e.g. {\"identity\": 1, \"pose\": \"t_pose\"}")
    json_b: StringProperty(name="Sample B JSON", default="", description="Overrides the choices above")
    count: IntProperty(name="Count", default=1, min=1, max=16)
    space: EnumProperty(name="Space", items=[(s, s.title(), f"the {s} space") for s in SPACES], default="clothing")
    swap_identity: BoolProperty(name="Identity", default=False)
    swap_clothing: BoolProperty(name="Clothing", default=True)
    swap_shape: BoolProperty(name="Shape", default=False)
    swap_pose: BoolProperty(name="Pose", default=False)
    steps: IntProperty(name="Steps", default=5, min=2, max=16)
    resolution: IntProperty(name="Resolution", default=64, min=16, max=512,
                            description="Extraction grid points along the longest side (higher is slower)")
    seed: IntProperty(name="Seed", default=0, min=0)
    spacing: FloatProperty(name="Spacing", default=0.8, min=0.0, unit="LENGTH",
                           description="Distance between the generated samples along X")


class NABC_ExportProps(bpy.types.PropertyGroup):
    format: EnumProperty(name="Format", items=[("GLB", "glTF (.glb)", "Binary glTF 2.0, Y up"),
                                               ("FBX", "FBX (.fbx)", "FBX, Z up, metres")], default="GLB")
    filepath: StringProperty(name="File", subtype="FILE_PATH", default="//dressed.glb")


def _is_armature(self, obj):
    return obj.type == "ARMATURE"


class NABC_SceneProps(bpy.types.PropertyGroup):
    body_object: PointerProperty(type=bpy.types.Object, name="Body", poll=_is_armature,
                                 description="The body armature the sections work on when none is selected")
    body: PointerProperty(type=NABC_BodyProps)
    garment: PointerProperty(type=NABC_GarmentProps)
    drape: PointerProperty(type=NABC_DrapeProps)
    pose: PointerProperty(type=NABC_PoseProps)
    model: PointerProperty(type=NABC_ModelProps)
    export: PointerProperty(type=NABC_ExportProps)


classes = (NABC_BodyProps, NABC_DesignField, NABC_Program, NABC_Named, NABC_GarmentProps, NABC_DrapeProps,
           NABC_PoseProps, NABC_ModelProps, NABC_ExportProps, NABC_SceneProps)


def register() -> None:
    bpy.types.Scene.neural_abc = PointerProperty(type=NABC_SceneProps)
    bpy.types.WindowManager.neural_abc_report = StringProperty(
        name="Last report", description="The last Neural-ABC message ('LEVEL: text')")


def unregister() -> None:
    del bpy.types.WindowManager.neural_abc_report
    del bpy.types.Scene.neural_abc
