"""Run by Blender's Python (PyPI's `bpy`, Blender as a module): imports a
character.usda with Blender's own USD importer and prints, as JSON, the
armature's bones and every pose bone's head in world space at the frames
asked for. Used by tests/test_usd_blender.py.

    python blender_usd_check.py FILE.usda FRAME...
"""

import json
import sys

import bpy

path, frames = sys.argv[1], [int(f) for f in sys.argv[2:]]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.usd_import(filepath=path, import_skeletons=True, set_frame_range=True)
scene = bpy.context.scene
arm = next(o for o in bpy.data.objects if o.type == "ARMATURE")
heads = {}
for f in frames:
    scene.frame_set(f)
    heads[f] = {b.name: list(arm.matrix_world @ b.head) for b in arm.pose.bones}
print("BLENDER-JSON " + json.dumps({
    "version": bpy.app.version_string,
    "bones": [b.name for b in arm.data.bones],
    "frame_range": [scene.frame_start, scene.frame_end],
    "meshes": sorted(o.name for o in bpy.data.objects if o.type == "MESH"),
    "heads": heads,
}))
