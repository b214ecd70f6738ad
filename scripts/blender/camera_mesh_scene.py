# SPDX-License-Identifier: Apache-2.0
"""A posed camera and two closed meshes in Blender's Z-up world, for the check
that DropletFX puts a DCC's camera and meshes where Blender does
(tests/cli/blender_camera_mesh.sh).

    blender -b --factory-startup -noaudio -P scripts/blender/camera_mesh_scene.py -- \\
        --out DIR [--width 160 --height 120 --spp 16]

writes into DIR:
  silhouette.exr  Cycles' render with a transparent film: its alpha is each
                  pixel's coverage by the meshes (box filter of 1 px)
  scene.glb       the meshes as glTF (Blender's exporter: +Y up)
  scene_zup.obj   the same meshes as OBJ in Blender's own axes (forward +Y,
                  up +Z: read with dfxtool -i:frame=zup)
  camera.json     the camera (export_camera below; the format is
                  docs/design.md §1, "Camera files")

The camera is placed and turned off every axis (yaw, pitch and roll), and
the meshes are an ellipsoid (smooth shaded, turned) and an icosphere (flat
shaded), so a wrong axis, sign or field of view moves a silhouette.
"""
import json
import math
import os
import sys

import bpy

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from dfx_cycles import reference_scene, script_options  # noqa: E402


def export_camera(camera, scene, path):
    """The camera in the JSON format DropletFX reads (dfx/camera.h
    read_camera_file): Blender's conventions (camera looks down its local -Z,
    +Y up; the world +Z up), matrix_world row by row."""
    data = camera.data
    render = scene.render
    m = camera.matrix_world
    out = {
        "up": "z",
        "world_from_camera": [[m[r][c] for c in range(4)] for r in range(4)],
        "type": data.type,
        "lens_mm": data.lens,
        "sensor_width_mm": data.sensor_width,
        "sensor_height_mm": data.sensor_height,
        "sensor_fit": data.sensor_fit,
        "shift_x": data.shift_x,
        "shift_y": data.shift_y,
        "resolution": [render.resolution_x * render.resolution_percentage // 100,
                       render.resolution_y * render.resolution_percentage // 100],
        "pixel_aspect": render.pixel_aspect_x / render.pixel_aspect_y,
    }
    with open(path, "w") as f:
        json.dump(out, f, indent=2)


def main():
    opts = script_options({"out": ".", "width": "160", "height": "120", "spp": "16"})
    out = opts["out"]
    scene = reference_scene(int(opts["width"]), int(opts["height"]), int(opts["spp"]))
    scene.render.film_transparent = True
    scene.cycles.max_bounces = 0  # a silhouette: camera rays only

    bpy.ops.object.camera_add(location=(1.3, -4.2, 1.6),
                              rotation=(math.radians(76), math.radians(9), math.radians(24)))
    camera = bpy.context.object
    camera.data.lens = 32
    camera.data.sensor_width = 36
    camera.data.sensor_fit = "AUTO"
    scene.camera = camera

    bpy.ops.mesh.primitive_uv_sphere_add(segments=48, ring_count=24, radius=1.1,
                                         location=(0.1, 0.4, 1.2),
                                         rotation=(math.radians(20), 0, math.radians(35)),
                                         scale=(1.0, 0.55, 0.8))
    ellipsoid = bpy.context.object
    ellipsoid.name = "ellipsoid"
    bpy.ops.object.shade_smooth()
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=0.4, location=(-1.6, 0.2, 0.2))
    ico = bpy.context.object
    ico.name = "icosphere"

    bpy.ops.object.select_all(action="DESELECT")
    for obj in (ellipsoid, ico):
        obj.select_set(True)
    bpy.ops.export_scene.gltf(filepath=os.path.join(out, "scene.glb"), export_format="GLB",
                              use_selection=True, export_yup=True, export_apply=True,
                              export_materials="NONE", export_texcoords=False)
    bpy.ops.wm.obj_export(filepath=os.path.join(out, "scene_zup.obj"),
                          export_selected_objects=True, forward_axis="Y", up_axis="Z",
                          export_materials=False, export_uv=False, export_normals=True)
    export_camera(camera, scene, os.path.join(out, "camera.json"))

    scene.render.filepath = os.path.join(out, "silhouette.exr")
    bpy.ops.render.render(write_still=True)


main()
