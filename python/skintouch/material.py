"""The optional render material (``--material``): a MaterialX network that mixes the three
colour textures by ``primvars:skintouch:blend``, with a UsdPreviewSurface that reads the baked
``primvars:displayColor`` as the universal fallback, bound to the touched mesh in the layer.

The network (MaterialX node ids, in the ``mtlx`` render context)::

    geompropvalue(skintouch:blend) ─ extract 0,1,2 ─> w_base, w_contact, w_surround
    geompropvalue(st) ─> image(base), image(contact), image(surround)
    mix(fg=base, bg=surround, mix=wb / (wb + ws))   (base·wb + surround·ws) / (wb + ws)
    mix(fg=contact, bg=that, mix=wc)                 the exact linear blend of the three
    standard_surface(base_color = that) ─> outputs:mtlx:surface

usd-core's ShaderSdrCompliance validator has no MaterialX node definitions, so it cannot check
these ids; tests skip that one validator for this reason.
"""

from __future__ import annotations

from pxr import Sdf, Usd, UsdShade

from skintouch.stage import ElasticMesh

LOOKS_SCOPE = "SkinTouchLooks"


def material_path(mesh: ElasticMesh) -> Sdf.Path:
    """Where the mesh's material goes: ``/<top prim>/SkinTouchLooks/<mesh name>Touch``."""
    top = mesh.path.GetPrefixes()[0]
    return top.AppendChild(LOOKS_SCOPE).AppendChild(f"{mesh.path.name}Touch")


def _shader(stage: Usd.Stage, path: Sdf.Path, shader_id: str) -> UsdShade.Shader:
    shader = UsdShade.Shader.Define(stage, path)
    shader.CreateIdAttr(shader_id)
    return shader


def author_touch_material(
    layer: Sdf.Layer, mesh: ElasticMesh, texture_paths: tuple[str, str, str], uv_primvar: str
) -> Sdf.Path:
    """Author the material of ``mesh`` in ``layer`` and bind it; returns the material's path.

    ``texture_paths`` (base, contact, surround) are asset paths as they should be written
    (relative to the layer's folder when possible).
    """
    stage = Usd.Stage.Open(layer)
    path = material_path(mesh)
    stage.DefinePrim(path.GetParentPath(), "Scope")
    material = UsdShade.Material.Define(stage, path)
    names_of = Sdf.ValueTypeNames
    scalar, color3, vector2, vector3 = (
        names_of.Float,
        names_of.Color3f,
        names_of.Float2,
        names_of.Float3,
    )
    token, asset, string = names_of.Token, names_of.Asset, names_of.String

    # Universal fallback: UsdPreviewSurface over the baked display colour.
    preview = _shader(stage, path.AppendChild("PreviewSurface"), "UsdPreviewSurface")
    reader = _shader(stage, path.AppendChild("DisplayColor"), "UsdPrimvarReader_float3")
    reader.CreateInput("varname", string).Set("displayColor")
    preview.CreateInput("diffuseColor", color3).ConnectToSource(
        reader.ConnectableAPI(), "result", UsdShade.AttributeType.Output
    )
    preview.CreateInput("roughness", scalar).Set(0.55)
    material.CreateSurfaceOutput().ConnectToSource(preview.ConnectableAPI(), "surface")

    # MaterialX: the three textures mixed by the blend primvar.
    def node(name: str, node_id: str, output_type: Sdf.ValueTypeName) -> UsdShade.Shader:
        shader = _shader(stage, path.AppendChild(name), node_id)
        shader.CreateOutput("out", output_type)
        return shader

    def link(shader: UsdShade.Shader, input_name: str, type_name, source: UsdShade.Shader):
        shader.CreateInput(input_name, type_name).ConnectToSource(source.ConnectableAPI(), "out")

    blend = node("Blend", "ND_geompropvalue_vector3", vector3)
    blend.CreateInput("geomprop", string).Set("skintouch:blend")
    weights = []
    for index, name in enumerate(("WeightBase", "WeightContact", "WeightSurround")):
        extract = node(name, "ND_extract_vector3", scalar)
        link(extract, "in", vector3, blend)
        extract.CreateInput("index", Sdf.ValueTypeNames.Int).Set(index)
        weights.append(extract)
    uv = node("TexCoord", "ND_geompropvalue_vector2", vector2)
    uv.CreateInput("geomprop", string).Set(uv_primvar)
    images = []
    for name, file in zip(
        ("BaseImage", "ContactImage", "SurroundImage"), texture_paths, strict=True
    ):
        image = node(name, "ND_image_color3", color3)
        file_input = image.CreateInput("file", asset)
        file_input.Set(Sdf.AssetPath(file))
        if not file.lower().endswith((".exr", ".hdr")):
            file_input.GetAttr().SetColorSpace("srgb_texture")  # 8/16-bit images are sRGB
        link(image, "texcoord", vector2, uv)
        images.append(image)
    rest = node("BaseAndSurround", "ND_add_float", scalar)
    link(rest, "in1", scalar, weights[0])
    link(rest, "in2", scalar, weights[2])
    guarded = node("BaseAndSurroundGuarded", "ND_add_float", scalar)
    link(guarded, "in1", scalar, rest)
    guarded.CreateInput("in2", scalar).Set(1e-6)
    ratio = node("BaseShare", "ND_divide_float", scalar)
    link(ratio, "in1", scalar, weights[0])
    link(ratio, "in2", scalar, guarded)
    first = node("MixBaseSurround", "ND_mix_color3", color3)
    link(first, "fg", color3, images[0])
    link(first, "bg", color3, images[2])
    link(first, "mix", scalar, ratio)
    second = node("MixContact", "ND_mix_color3", color3)
    link(second, "fg", color3, images[1])
    link(second, "bg", color3, first)
    link(second, "mix", scalar, weights[1])
    surface = _shader(
        stage, path.AppendChild("StandardSurface"), "ND_standard_surface_surfaceshader"
    )
    surface.CreateOutput("out", token)
    link(surface, "base_color", color3, second)
    surface.CreateInput("specular_roughness", scalar).Set(0.5)
    material.CreateSurfaceOutput("mtlx").ConnectToSource(surface.ConnectableAPI(), "out")

    mesh_prim = stage.OverridePrim(mesh.path)
    UsdShade.MaterialBindingAPI.Apply(mesh_prim).Bind(material)
    return path
