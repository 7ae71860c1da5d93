# A flashmat glb as Blender sees it (issue 16): import it with Blender's own glTF importer,
# check that the importer wired the maps into a Principled BSDF, and render the capture's
# flash view with Cycles, so a test can compare the frame with the server's own preview.
#
#   blender -b --factory-startup --python-exit-code 3 -P tools/blender/check_glb.py -- \
#       IN.glb OUT.png [RESOLUTION] [SAMPLES]
#
# The scene is the capture's (core/include/flashmat/render/render.h, FlashGeometry): a camera on the
# plane's axis with a 50 degree field of view that just covers the plane, and a point light at
# the lens. The light's power is calibrated the way core defines the flash: a white Lambertian
# plane in its place renders 1.0 at the centre. OUT.png is 8-bit sRGB (view transform
# Standard), background black. Prints one line `flashmat-blender: {json}` with the findings;
# a failed check raises, which --python-exit-code turns into exit status 3.
import json
import math
import os
import sys
import tempfile

import bpy
import mathutils
import numpy

# Debian 12's Blender 3.4 glTF importer still says numpy.bool, an alias NumPy 1.24 removed.
if "bool" not in numpy.__dict__:
    numpy.bool = bool

FOV_DEGREES = 50.0  # core's kTrainingFovDegrees


def fail(message):
    raise SystemExit("flashmat-blender: " + message)


def args():
    if "--" not in sys.argv:
        fail("usage: ... -P check_glb.py -- IN.glb OUT.png [RESOLUTION] [SAMPLES]")
    a = sys.argv[sys.argv.index("--") + 1:]
    if len(a) < 2:
        fail("usage: ... -P check_glb.py -- IN.glb OUT.png [RESOLUTION] [SAMPLES]")
    return a[0], a[1], int(a[2]) if len(a) > 2 else 128, int(a[3]) if len(a) > 3 else 32


def image_upstream(socket, depth=0):
    """The image texture feeding `socket` through any converter nodes (normal map, separate
    colour, maths), or None."""
    if depth > 8 or not socket.is_linked:
        return None
    node = socket.links[0].from_node
    if node.type == "TEX_IMAGE":
        return node.image.name if node.image else None
    for s in node.inputs:
        found = image_upstream(s, depth + 1)
        if found:
            return found
    return None


def plane_frame(obj):
    """Centre, unit normal, side length and up direction of the imported plane, in world space."""
    mesh = obj.data
    world = obj.matrix_world
    verts = [world @ v.co for v in mesh.vertices]
    if len(mesh.polygons) < 1 or len(verts) < 4:
        fail("the glb's mesh is not a plane (%d faces)" % len(mesh.polygons))
    centre = sum(verts, mathutils.Vector()) / len(verts)
    normal = (world.to_3x3() @ mesh.polygons[0].normal).normalized()
    side = max((a - b).length for a in verts for b in verts) / math.sqrt(2.0)
    # The image's row 0 is the plane's +V edge: up on screen is the direction of growing V.
    uv = mesh.uv_layers.active.data
    loops = mesh.polygons[0].loop_indices
    (l0, l1, l2) = loops[0], loops[1], loops[2]
    p0, p1, p2 = (world @ mesh.vertices[mesh.loops[l].vertex_index].co for l in (l0, l1, l2))
    t0, t1, t2 = uv[l0].uv, uv[l1].uv, uv[l2].uv
    e1, e2 = p1 - p0, p2 - p0
    dv1, dv2 = t1.y - t0.y, t2.y - t0.y
    du1, du2 = t1.x - t0.x, t2.x - t0.x
    det = du1 * dv2 - du2 * dv1
    up = ((e2 * du1 - e1 * du2) / det).normalized()
    return centre, normal, side, up


def look_along(camera_obj, direction, up):
    # Blender cameras look down their -Z with +Y up.
    z = -direction.normalized()
    y = (up - z * up.dot(z)).normalized()
    x = y.cross(z)
    camera_obj.matrix_world = mathutils.Matrix(
        ((x.x, y.x, z.x, camera_obj.location.x),
         (x.y, y.y, z.y, camera_obj.location.y),
         (x.z, y.z, z.z, camera_obj.location.z),
         (0, 0, 0, 1)))


def render_linear_centre(scene, path):
    """Render to an OpenEXR (scene-linear) and return the centre pixel's mean."""
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    img = bpy.data.images.load(path)
    w, h = img.size
    px = img.pixels[:]
    values = []
    for j in range(h // 2 - 1, h // 2 + 1):
        for i in range(w // 2 - 1, w // 2 + 1):
            k = 4 * (j * w + i)
            values.extend(px[k:k + 3])
    bpy.data.images.remove(img)
    return sum(values) / len(values)


def main():
    glb, out_png, resolution, samples = args()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.import_scene.gltf(filepath=glb)
    scene = bpy.context.scene
    meshes = [o for o in scene.objects if o.type == "MESH"]
    if len(meshes) != 1:
        fail("expected one mesh, the importer made %d" % len(meshes))
    obj = meshes[0]
    material = obj.active_material
    if material is None or not material.use_nodes:
        fail("the plane has no node material")
    bsdf = [n for n in material.node_tree.nodes if n.type == "BSDF_PRINCIPLED"]
    if len(bsdf) != 1:
        fail("expected one Principled BSDF, found %d" % len(bsdf))
    bsdf = bsdf[0]
    wired = {name: image_upstream(bsdf.inputs[name])
             for name in ("Base Color", "Metallic", "Roughness", "Normal", "Specular",
                          "Specular Tint")
             if name in bsdf.inputs}
    specular = bsdf.inputs["Specular"]
    specular_constant = None if specular.is_linked else specular.default_value
    normal_map = any(n.type == "NORMAL_MAP" for n in material.node_tree.nodes)
    images = sorted(i.name for i in bpy.data.images)

    centre, normal, side, up = plane_frame(obj)
    distance = (side / 2.0) / math.tan(math.radians(FOV_DEGREES) / 2.0)
    eye = centre + normal * distance

    camera_data = bpy.data.cameras.new("capture camera")
    camera_data.angle = math.radians(FOV_DEGREES)
    camera_data.sensor_fit = "AUTO"
    camera_data.clip_start = distance / 100.0
    camera_obj = bpy.data.objects.new("capture camera", camera_data)
    scene.collection.objects.link(camera_obj)
    camera_obj.location = eye
    look_along(camera_obj, -normal, up)
    scene.camera = camera_obj

    light_data = bpy.data.lights.new("flash", type="POINT")
    light_data.shadow_soft_size = 0.0
    light_obj = bpy.data.objects.new("flash", light_data)
    scene.collection.objects.link(light_obj)
    light_obj.location = eye

    world = bpy.data.worlds.new("black")
    world.use_nodes = False
    world.color = (0, 0, 0)
    scene.world = world

    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    scene.cycles.max_bounces = 1
    scene.render.resolution_x = resolution
    scene.render.resolution_y = resolution
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    scene.view_settings.look = "None"
    scene.view_settings.exposure = 0.0
    scene.view_settings.gamma = 1.0
    scene.display_settings.display_device = "sRGB"

    # Calibrate the flash on a white Lambertian copy of the plane: centre radiance 1.0.
    theory_w = 4.0 * math.pi ** 2 * distance ** 2
    light_data.energy = theory_w
    textured = obj.data.materials[0]
    white = bpy.data.materials.new("white lambert")
    white.use_nodes = True
    nodes = white.node_tree.nodes
    for n in list(nodes):
        nodes.remove(n)
    diffuse = nodes.new("ShaderNodeBsdfDiffuse")
    diffuse.inputs["Color"].default_value = (1, 1, 1, 1)
    diffuse.inputs["Roughness"].default_value = 0.0
    output = nodes.new("ShaderNodeOutputMaterial")
    white.node_tree.links.new(diffuse.outputs["BSDF"], output.inputs["Surface"])
    obj.data.materials[0] = white
    saved_samples = scene.cycles.samples
    scene.cycles.samples = 8
    with tempfile.TemporaryDirectory() as tmp:
        centre_value = render_linear_centre(scene, os.path.join(tmp, "white.exr"))
    scene.cycles.samples = saved_samples
    if not (centre_value > 0):
        fail("the calibration render is black")
    light_data.energy = theory_w / centre_value
    obj.data.materials[0] = textured

    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_mode = "RGB"
    scene.render.image_settings.color_depth = "8"
    scene.render.filepath = out_png
    bpy.ops.render.render(write_still=True)

    print("flashmat-blender: " + json.dumps({
        "blender": bpy.app.version_string,
        "wired": wired,
        "normal_map_node": normal_map,
        "specular_constant": specular_constant,
        "images": images,
        "plane_side_m": side,
        "camera_distance_m": distance,
        "flash_w": light_data.energy,
        "calibration": centre_value,
    }, sort_keys=True), flush=True)


main()
