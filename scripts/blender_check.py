"""character.glb and motion.bvh in Blender (Debian's `blender` package, 3.4),
headless: imports both, compares the glTF armature's joints with the BVH's at
a frame, and renders that frame of the character to a PNG (Cycles, CPU).
Not run in CI (Debian's Blender is large; CI checks the USD export with the
`bpy` wheel instead, tests/test_usd_blender.py).

    blender -b --factory-startup --python-exit-code 1 --python scripts/blender_check.py -- \
        --dir out/demo [--frame 1200] [--png docs/demo-character.png] [--extra OTHER.glb ...]

`--extra` adds more characters (e.g. another solve's character.glb, same
motion), each shifted sideways by `--spacing` metres, to show them side by side.
Exit code 1 when a joint differs by more than `--tolerance` mm.
"""

import argparse
import builtins
import math
import sys

import bpy
import numpy
from mathutils import Vector

# Debian's Blender 3.4 with Python 3.11 / numpy >= 1.24: its BVH importer opens files
# with mode "rU" (refused by Python 3.11) and its glTF importer uses numpy.bool (gone)
_open = builtins.open


def _open_without_u(file, mode="r", *args, **kwargs):
    return _open(file, mode.replace("U", ""), *args, **kwargs)


builtins.open = _open_without_u
if not hasattr(numpy, "bool"):
    numpy.bool = bool


def parse():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    p = argparse.ArgumentParser(prog="blender_check.py")
    p.add_argument("--dir", required=True, help="a solve's output directory (motion.bvh, character.glb)")
    p.add_argument("--frame", type=int, default=None, help="BVH frame (0-based; default: the middle)")
    p.add_argument("--png", default=None, help="render the frame to this PNG")
    p.add_argument("--extra", nargs="*", default=[], help="more character.glb files to show beside it")
    p.add_argument("--spacing", type=float, default=1.0, help="sideways spacing of --extra characters (m)")
    p.add_argument("--tolerance", type=float, default=0.5, help="largest joint difference allowed (mm)")
    p.add_argument("--size", default="1280x800")
    p.add_argument("--samples", type=int, default=32)
    return p.parse_args(argv)


def new_objects(before):
    return [o for o in bpy.data.objects if o.name not in before]


def import_glb(path):
    before = {o.name for o in bpy.data.objects}
    bpy.ops.import_scene.gltf(filepath=path)
    objs = new_objects(before)
    arm = next(o for o in objs if o.type == "ARMATURE")
    return arm, objs


def main():
    a = parse()
    d = a.dir.rstrip("/")
    scene = bpy.context.scene
    for o in list(bpy.data.objects):
        bpy.data.objects.remove(o, do_unlink=True)

    # BVH: Y-up file -> Blender Z-up, (x, y, z) -> (x, -z, y); scene fps from the file
    before = {o.name for o in bpy.data.objects}
    bpy.ops.import_anim.bvh(filepath=f"{d}/motion.bvh", global_scale=1.0, rotate_mode="NATIVE",
                            axis_forward="-Z", axis_up="Y", update_scene_fps=True, update_scene_duration=True)
    bvh = new_objects(before)[0]
    frames = scene.frame_end - scene.frame_start + 1
    frame = a.frame if a.frame is not None else frames // 2
    fps = scene.render.fps / scene.render.fps_base

    arm, objs = import_glb(f"{d}/character.glb")
    extras = []
    for k, path in enumerate(a.extra):
        earm, eobjs = import_glb(path)
        shift = Vector(((k + 1) * a.spacing, 0.0, 0.0))
        for o in eobjs:
            if o.parent is None:
                o.location += shift
        extras.append((earm, eobjs))

    # the glTF importer puts keyframe t at scene frame t * fps (+ its start);
    # find the offset against the BVH (scene frame = frame_start + BVH frame)
    def heads(obj, f):
        scene.frame_set(f)
        return {b.name: obj.matrix_world @ b.head for b in obj.pose.bones}

    target = scene.frame_start + frame
    ref = heads(bvh, target)
    best = None
    for off in (0, 1, -1):
        h = heads(arm, target + off)
        common = [n for n in ref if n in h]
        err = max((ref[n] - h[n]).length for n in common)
        if best is None or err < best[0]:
            best = (err, off, len(common))
    err, off, n = best
    print(f"blender_check: {n} joints, frame {frame} (scene {target}, glTF offset {off:+d}), "
          f"largest glTF - BVH joint difference {err * 1e3:.4f} mm at {fps:g} fps")

    if a.png:
        render(a, scene, target + off, [objs] + [e[1] for e in extras], arm)
    if err * 1e3 > a.tolerance:
        print(f"blender_check: FAIL, more than {a.tolerance} mm")
        sys.exit(1)


def render(a, scene, frame, groups, arm):
    scene.frame_set(frame)
    bones = {b.name: arm.matrix_world @ b.head for b in arm.pose.bones}
    left = bones["l_hip"] - bones["r_hip"]
    left.z = 0.0
    forward = left.normalized().cross(Vector((0.0, 0.0, 1.0)))
    deps = bpy.context.evaluated_depsgraph_get()
    lo = Vector((math.inf,) * 3)
    hi = Vector((-math.inf,) * 3)
    for objs in groups:
        for o in objs:
            if o.type != "MESH":
                continue
            ev = o.evaluated_get(deps)
            me = ev.to_mesh()
            for v in me.vertices:
                p = ev.matrix_world @ v.co
                lo = Vector(map(min, lo, p))
                hi = Vector(map(max, hi, p))
            ev.to_mesh_clear()
    centre = (lo + hi) / 2
    size = max((hi - lo).length, 1.0)
    # floor, sun, sky
    bpy.ops.mesh.primitive_plane_add(size=40, location=(centre.x, centre.y, 0.0))
    floor = bpy.context.object
    mat = bpy.data.materials.new("floor")
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.55, 0.56, 0.58, 1)
    floor.data.materials.append(mat)
    bpy.ops.object.light_add(type="SUN", rotation=(math.radians(50), math.radians(10), math.radians(-35)))
    bpy.context.object.data.energy = 3.5
    world = scene.world or bpy.data.worlds.new("world")
    scene.world = world
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.80, 0.85, 0.92, 1)
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.8
    # camera in front of the first character, a little to its left and above
    direction = (forward + 0.45 * left.normalized() + Vector((0.0, 0.0, 0.3))).normalized()
    cam_loc = centre + direction * (1.9 * size)
    bpy.ops.object.camera_add(location=cam_loc)
    cam = bpy.context.object
    cam.rotation_euler = (centre - cam_loc).to_track_quat("-Z", "Y").to_euler()
    cam.data.lens = 50
    scene.camera = cam
    w, h = (int(x) for x in a.size.split("x"))
    scene.render.resolution_x, scene.render.resolution_y = w, h
    scene.render.resolution_percentage = 100
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = a.samples
    scene.cycles.use_denoising = False  # Debian builds Blender without OpenImageDenoise
    scene.render.image_settings.file_format = "PNG"
    scene.render.filepath = a.png
    bpy.ops.render.render(write_still=True)
    print(f"blender_check: wrote {a.png}")


main()
