#!/usr/bin/env python3
"""Converts a radcast TOML scene (and the MGF files it imports) into a Mitsuba 3 scene.

    python3 tools/mitsuba/to_mitsuba.py SCENE.toml OUT_DIR [--width W --height H --spp N]

writes OUT_DIR/scene.xml and OUT_DIR/meshes/*.obj (cones, rings and polygons, which Mitsuba
has no analytic shape for). Only the Python standard library is needed. A development tool:
not part of the product, not run by CI (see README.md, which also lists every mapping
decision and its doubts).

What it understands is what the accuracy suite uses, and it refuses the rest with an error
rather than guessing: two-sided emission, an [[import]] with a transform, MGF entities other
than m/c/rd/rs/ed, v/p/n, f, sph, cyl, cone, ring, o, and MGF colours with chromaticities.
"""

import argparse
import math
import os
import sys
import tomllib

# radcast's constants (src/material/mod.rs): below this GGX alpha a lobe is perfectly smooth.
SMOOTH_ALPHA = 1e-3
# ... and an ior this close to 1 is a smooth pass-through whatever the roughness.
PASS_THROUGH_IOR = 1e-4
# Segments around the axis of a tessellated cone or ring (relative area error ~ (pi/N)^2 / 2).
SEGMENTS = 512


class Unsupported(Exception):
    pass


# --------------------------------------------------------------------------- vectors
def sub(a, b):
    return [x - y for x, y in zip(a, b)]


def add(a, b):
    return [x + y for x, y in zip(a, b)]


def mul(a, s):
    return [x * s for x in a]


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def cross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def norm(a):
    length = math.sqrt(dot(a, a))
    if length == 0:
        raise Unsupported("zero-length vector")
    return [x / length for x in a]


def basis(n):
    """Unit a, b with a x b = n (n unit)."""
    helper = [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0]
    a = norm(cross(helper, n))
    b = cross(n, a)
    return a, b


def f(x):
    return f"{x:.9g}"


def vec(v):
    return ", ".join(f(x) for x in v)


def matrix(cols, origin):
    """Row-major 4x4 of the affine map with columns cols[0..2] and translation origin."""
    rows = []
    for i in range(3):
        rows += [cols[0][i], cols[1][i], cols[2][i], origin[i]]
    rows += [0, 0, 0, 1]
    return " ".join(f(x) for x in rows)


# --------------------------------------------------------------------------- materials
class Material:
    def __init__(self, name, diffuse=(0, 0, 0), specular=(0, 0, 0), transmission=(0, 0, 0),
                 roughness=0.0, ior=1.5, emission=(0, 0, 0), two_sided_emission=False):
        self.name = name
        self.diffuse = list(diffuse)
        self.specular = list(specular)
        self.transmission = list(transmission)
        self.roughness = roughness
        self.ior = ior
        self.emission = list(emission)
        self.two_sided_emission = two_sided_emission

    @staticmethod
    def from_toml(name, t):
        known = {"diffuse", "specular", "transmission", "roughness", "ior", "emission",
                 "emission_two_sided"}
        extra = set(t) - known
        if extra:
            raise Unsupported(f"material {name}: keys {sorted(extra)}")
        return Material(name, t.get("diffuse", [0, 0, 0]), t.get("specular", [0, 0, 0]),
                        t.get("transmission", [0, 0, 0]), float(t.get("roughness", 0.0)),
                        float(t.get("ior", 1.5)), t.get("emission", [0, 0, 0]),
                        bool(t.get("emission_two_sided", False)))


def rgb(name, c):
    return f'<rgb name="{name}" value="{vec(c)}"/>'


def conductor(s, alpha):
    """radcast's specular lobe: GGX with F = 1, scaled by `s` (Mitsuba: material "none")."""
    if alpha < SMOOTH_ALPHA:
        return f'<bsdf type="conductor"><string name="material" value="none"/>{rgb("specular_reflectance", s)}</bsdf>'
    return (f'<bsdf type="roughconductor"><string name="material" value="none"/>'
            f'<string name="distribution" value="ggx"/><float name="alpha" value="{f(alpha)}"/>'
            f'{rgb("specular_reflectance", s)}</bsdf>')


def dielectric(t, alpha, ior):
    """radcast's transmission lobe: `t` times the (rough) dielectric of index `ior`."""
    if ior < 1 + PASS_THROUGH_IOR:
        # radcast treats this as a smooth pass-through; Mitsuba has no equal (the `null` BSDF
        # would drop the lobe's Fresnel reflection and its weight).
        raise Unsupported(f"ior {ior}: a pass-through dielectric")
    common = (f'<float name="int_ior" value="{f(ior)}"/><float name="ext_ior" value="1"/>'
              f'{rgb("specular_reflectance", t)}{rgb("specular_transmittance", t)}')
    if alpha < SMOOTH_ALPHA:
        return f'<bsdf type="dielectric">{common}</bsdf>'
    return (f'<bsdf type="roughdielectric"><string name="distribution" value="ggx"/>'
            f'<float name="alpha" value="{f(alpha)}"/>{common}</bsdf>')


def blend(first, second, w):
    """(1 - w) * first + w * second."""
    return f'<bsdf type="blendbsdf"><float name="weight" value="{f(w)}"/>{first}{second}</bsdf>'


def bsdf(m, mixed="blend"):
    """The Mitsuba BSDF meaning radcast's `diffuse/pi + specular*ggx + transmission*diel`.

    Mitsuba's blendbsdf is a convex combination, so each lobe is written at its weight's
    inverse: with w_s = max(specular), w_t = max(transmission), the lobes get reflectances
    diffuse / (1 - w_s - w_t), specular / w_s, transmission / w_t (each <= 1 because radcast
    requires diffuse + specular + transmission <= 1 per channel; checked below).
    """
    d, s, t = m.diffuse, m.specular, m.transmission
    ws, wt = max(s), max(t)
    if mixed == "plugin" and sum(1 for c in (d, s, t) if max(c) > 0) > 1:
        # radcast_bsdf.py: the exact mixed model (needs render.py's registration).
        return ('<bsdf type="radcast_mixed">'
                + "".join(f'<string name="{k}" value="{" ".join(f(x) for x in c)}"/>'
                          for k, c in (("diffuse", d), ("specular", s), ("transmission", t)))
                + f'<float name="alpha" value="{f(m.roughness)}"/><float name="ior" value="{f(m.ior)}"/></bsdf>')
    parts = []  # (weight, reflectance, maker)
    if max(d) > 0:
        parts.append([1.0 - ws - wt, d, lambda c: f'<bsdf type="diffuse">{rgb("reflectance", c)}</bsdf>'])
    if ws > 0:
        parts.append([ws, s, lambda c: conductor(c, m.roughness)])
    if wt > 0:
        parts.append([wt, t, lambda c: dielectric(c, m.roughness, m.ior)])
    lobes = []
    if len(parts) == 1:
        lobes.append((1.0, parts[0][2](parts[0][1])))
    elif parts:
        total = sum(p[0] for p in parts)
        for w, c, make in parts:
            if w <= 0:
                raise Unsupported(f"material {m.name}: no room for the diffuse lobe's weight")
            scaled = mul(c, total / w)
            if max(scaled) > 1 + 1e-6:
                raise Unsupported(f"material {m.name}: a lobe would need reflectance > 1")
            lobes.append((w / total, make([min(x, 1.0) for x in scaled])))
    if not lobes:
        inner = f'<bsdf type="diffuse">{rgb("reflectance", [0, 0, 0])}</bsdf>'
    elif len(lobes) == 1:
        inner = lobes[0][1]
    else:
        # Fold from the last lobe: acc = lobe_k; acc = blend(lobe_j, acc, W_after / W_total).
        acc_w, acc = lobes[-1]
        for w, x in reversed(lobes[:-1]):
            total = w + acc_w
            acc = blend(x, acc, acc_w / total)
            acc_w = total
        inner = acc
    if wt > 0:
        # Mitsuba's twosided refuses transmissive BSDFs: the opaque lobes of a mixed
        # transmissive material reflect from the front only here (radcast: both sides).
        return inner
    return f'<bsdf type="twosided">{inner}</bsdf>'


# --------------------------------------------------------------------------- meshes
class Meshes:
    def __init__(self, out_dir):
        self.dir = os.path.join(out_dir, "meshes")
        os.makedirs(self.dir, exist_ok=True)
        self.n = 0

    def write(self, verts, tris, normals=None):
        """An OBJ of triangles (0-based indices), optional per-vertex normals."""
        self.n += 1
        name = f"mesh{self.n:04d}.obj"
        with open(os.path.join(self.dir, name), "w") as out:
            for v in verts:
                out.write(f"v {vec(v).replace(',', '')}\n")
            if normals:
                for n in normals:
                    out.write(f"vn {vec(n).replace(',', '')}\n")
            for a, b, c in tris:
                if normals:
                    out.write(f"f {a + 1}//{a + 1} {b + 1}//{b + 1} {c + 1}//{c + 1}\n")
                else:
                    out.write(f"f {a + 1} {b + 1} {c + 1}\n")
        return f"meshes/{name}"


def polygon(verts):
    """Fan triangles of a convex polygon, counter-clockwise from the front (normal kept)."""
    return verts, [(0, i, i + 1) for i in range(1, len(verts) - 1)]


def cone_mesh(base, r0, top, r1):
    """The open cone (or tube) base..top, outward normals, smooth vertex normals."""
    axis = sub(top, base)
    h = math.sqrt(dot(axis, axis))
    a = norm(axis)
    p, q = basis(a)
    verts, normals, tris = [], [], []
    for i in range(SEGMENTS + 1):
        phi = 2 * math.pi * i / SEGMENTS
        e = add(mul(p, math.cos(phi)), mul(q, math.sin(phi)))
        n = norm(add(mul(e, h), mul(a, r0 - r1)))
        verts += [add(base, mul(e, r0)), add(top, mul(e, r1))]
        normals += [n, n]
    for i in range(SEGMENTS):
        b0, t0, b1, t1 = 2 * i, 2 * i + 1, 2 * i + 2, 2 * i + 3
        for tri in ((b0, b1, t1), (b0, t1, t0)):
            x, y, z = (verts[k] for k in tri)
            g = cross(sub(y, x), sub(z, x))
            if dot(g, g) < 1e-30:
                continue  # the apex half of a pointed cone
            if dot(g, normals[tri[0]]) < 0:
                tri = (tri[0], tri[2], tri[1])
            tris.append(tri)
    # Orientation check: every triangle's geometric normal agrees with its vertex normal.
    for tri in tris:
        x, y, z = (verts[k] for k in tri)
        assert dot(cross(sub(y, x), sub(z, x)), normals[tri[0]]) > 0
    return verts, tris, normals


def ring_mesh(center, normal, r_in, r_out):
    n = norm(normal)
    a, b = basis(n)
    verts, tris = [], []
    for i in range(SEGMENTS):
        phi = 2 * math.pi * i / SEGMENTS
        e = add(mul(a, math.cos(phi)), mul(b, math.sin(phi)))
        verts += [add(center, mul(e, r_in)), add(center, mul(e, r_out))]
    for i in range(SEGMENTS):
        i0, o0 = 2 * i, 2 * i + 1
        i1, o1 = (2 * i + 2) % (2 * SEGMENTS), (2 * i + 3) % (2 * SEGMENTS)
        for tri in ((i0, o0, o1), (i0, o1, i1)):
            x, y, z = (verts[k] for k in tri)
            if dot(cross(sub(y, x), sub(z, x)), n) < 0:
                tri = (tri[0], tri[2], tri[1])
            tris.append(tri)
    return verts, tris


# --------------------------------------------------------------------------- shapes
def shape_xml(obj, meshes):
    """(xml_without_material, kind) of one radcast object (a TOML [[objects]] table)."""
    kind = obj["shape"]
    if kind == "quad":
        o, u, v = obj["origin"], obj["u"], obj["v"]
        n = norm(cross(u, v))
        c = add(o, mul(add(u, v), 0.5))
        return f'<shape type="rectangle"><transform name="to_world"><matrix value="{matrix([mul(u, 0.5), mul(v, 0.5), n], c)}"/></transform>'
    if kind == "sphere":
        return f'<shape type="sphere"><point name="center" value="{vec(obj["center"])}"/><float name="radius" value="{f(obj["radius"])}"/>'
    if kind == "cylinder":
        return (f'<shape type="cylinder"><point name="p0" value="{vec(obj["base"])}"/>'
                f'<point name="p1" value="{vec(obj["top"])}"/><float name="radius" value="{f(obj["radius"])}"/>')
    if kind == "cone":
        r0, r1 = float(obj["base_radius"]), float(obj["top_radius"])
        if r0 == r1:
            return shape_xml({"shape": "cylinder", "base": obj["base"], "top": obj["top"], "radius": r0}, meshes)
        verts, tris, normals = cone_mesh(obj["base"], r0, obj["top"], r1)
        path = meshes.write(verts, tris, normals)
        return f'<shape type="obj"><string name="filename" value="{path}"/><boolean name="face_normals" value="false"/>'
    if kind == "disc":
        r_in = float(obj.get("inner_radius", 0.0))
        n = norm(obj["normal"])
        if r_in == 0:
            a, b = basis(n)
            r = float(obj["radius"])
            return f'<shape type="disk"><transform name="to_world"><matrix value="{matrix([mul(a, r), mul(b, r), n], obj["center"])}"/></transform>'
        verts, tris = ring_mesh(obj["center"], n, r_in, float(obj["radius"]))
        path = meshes.write(verts, tris)
        return f'<shape type="obj"><string name="filename" value="{path}"/><boolean name="face_normals" value="true"/>'
    if kind == "polygon":
        verts, tris = polygon(obj["vertices"])
        path = meshes.write(verts, tris)
        return f'<shape type="obj"><string name="filename" value="{path}"/><boolean name="face_normals" value="true"/>'
    raise Unsupported(f"shape {kind}")


# --------------------------------------------------------------------------- MGF subset
def load_mgf(path):
    """(materials, objects) of an MGF file in the subset the suite writes (see module doc).

    Mirrors radcast's reader (src/scene/mgf) for that subset: a neutral `c` is RGB (1,1,1),
    so `rd x` -> diffuse (x,x,x), `rs x a` -> specular (x,x,x) with roughness a, `ed x` ->
    emission x/pi (photometric radiance, K = 1); `f` -> polygon, `sph` -> sphere, `cyl` ->
    open cylinder, `cone` -> cone (equal radii: cylinder), `ring` -> disc with the centre
    vertex's normal.
    """
    mats, objs, verts = {}, [], {}
    cur_mat, cur_vert, defining = None, None, None
    with open(path) as fh:
        lines = fh.read().replace("\\\n", " ").splitlines()
    for no, line in enumerate(lines, 1):
        w = line.split()
        if not w or w[0].startswith("#"):
            continue
        op, args = w[0], w[1:]
        where = f"{path}:{no}"
        if op == "m":
            name = args[0]
            if len(args) > 1 and args[1] == "=":
                mats[name] = Material(name)
                cur_mat = name
                defining = "m"
            else:
                if name not in mats:
                    raise Unsupported(f"{where}: material {name} used before definition")
                cur_mat, defining = name, None
        elif op == "c":
            if args:
                raise Unsupported(f"{where}: named colours")
        elif op in ("cxy", "cspec", "cct", "cmix", "xf", "i", "ies", "sides", "ir", "td", "ts", "fh", "prism", "torus"):
            raise Unsupported(f"{where}: MGF entity {op}")
        elif op == "rd":
            x = float(args[0])
            mats[cur_mat].diffuse = [x, x, x]
        elif op == "rs":
            x, a = float(args[0]), float(args[1])
            mats[cur_mat].specular = [x, x, x]
            mats[cur_mat].roughness = min(a, 1.0)
        elif op == "ed":
            x = float(args[0]) / math.pi
            mats[cur_mat].emission = [x, x, x]
        elif op == "v":
            cur_vert = args[0]
            verts[cur_vert] = {"p": None, "n": None}
            defining = "v"
        elif op == "p":
            verts[cur_vert]["p"] = [float(x) for x in args]
        elif op == "n":
            verts[cur_vert]["n"] = [float(x) for x in args]
        elif op == "o":
            pass
        elif op == "f":
            objs.append({"shape": "polygon", "vertices": [verts[a]["p"] for a in args], "material": cur_mat})
        elif op == "sph":
            objs.append({"shape": "sphere", "center": verts[args[0]]["p"], "radius": abs(float(args[1])), "material": cur_mat})
        elif op == "cyl":
            objs.append({"shape": "cylinder", "base": verts[args[0]]["p"], "top": verts[args[2]]["p"],
                         "radius": abs(float(args[1])), "material": cur_mat})
        elif op == "cone":
            objs.append({"shape": "cone", "base": verts[args[0]]["p"], "base_radius": abs(float(args[1])),
                         "top": verts[args[2]]["p"], "top_radius": abs(float(args[3])), "material": cur_mat})
        elif op == "ring":
            v = verts[args[0]]
            if v["n"] is None:
                raise Unsupported(f"{where}: ring centre without a normal")
            objs.append({"shape": "disc", "center": v["p"], "normal": v["n"], "inner_radius": float(args[1]),
                         "radius": float(args[2]), "material": cur_mat})
        else:
            raise Unsupported(f"{where}: MGF entity {op}")
    for m in mats.values():
        if max(m.emission) > 0:
            # radcast: two-sided (default) planar emitters emit from both sides.
            pass
    return mats, objs


# --------------------------------------------------------------------------- scene
def convert(scene_path, out_dir, width=None, height=None, spp=64, mixed="blend"):
    """Writes out_dir/scene.xml; `mixed` = "blend" (Mitsuba's blendbsdf, see README) or
    "plugin" (radcast_bsdf.py's exact model for materials with more than one lobe)."""
    with open(scene_path, "rb") as fh:
        t = tomllib.load(fh)
    os.makedirs(out_dir, exist_ok=True)
    meshes = Meshes(out_dir)
    mats = {n: Material.from_toml(n, m) for n, m in t.get("materials", {}).items()}
    objects = list(t.get("objects", []))
    for imp in t.get("import", []):
        extra = set(imp) - {"file", "materials", "exclude_materials"}
        if extra:
            raise Unsupported(f"[[import]] keys {sorted(extra)} (transforms are not converted)")
        mgf = os.path.join(os.path.dirname(scene_path), imp["file"])
        imats, iobjs = load_mgf(mgf)
        remap = imp.get("materials", {})
        exclude = set(imp.get("exclude_materials", []))
        for o in iobjs:
            name = o["material"]
            if name in exclude:
                continue
            if name in remap:
                o["material"] = remap[name]
            else:
                if name in mats and mats[name] is not imats[name]:
                    raise Unsupported(f"MGF material {name} clashes with a TOML material")
                mats[name] = imats[name]
                if max(imats[name].emission) > 0 and o["shape"] == "polygon":
                    raise Unsupported(f"planar MGF emitter {name}: radcast emits from both sides")
            objects.append(o)

    cam = t["camera"]
    w = width or cam["width"]
    h = height or cam["height"]
    out = ['<?xml version="1.0" encoding="utf-8"?>',
           f"<!-- Converted from {os.path.basename(scene_path)} by tools/mitsuba/to_mitsuba.py -->",
           '<scene version="3.0.0">',
           '<integrator type="path"><integer name="max_depth" value="-1"/></integrator>',
           '<sensor type="perspective">',
           f'  <float name="fov" value="{f(cam["vfov"])}"/><string name="fov_axis" value="y"/>',
           f'  <transform name="to_world"><lookat origin="{vec(cam["eye"])}" target="{vec(cam["target"])}" up="{vec(cam["up"])}"/></transform>',
           f'  <sampler type="independent"><integer name="sample_count" value="{spp}"/></sampler>',
           f'  <film type="hdrfilm"><integer name="width" value="{w}"/><integer name="height" value="{h}"/>',
           '    <string name="pixel_format" value="rgb"/><string name="component_format" value="float32"/>',
           '    <rfilter type="box"/></film>',
           '</sensor>']
    for name, m in mats.items():
        out.append(f'<!-- {name} -->')
        out.append(bsdf(m, mixed).replace("<bsdf ", f'<bsdf id="{xml_id(name)}" ', 1))
    for i, o in enumerate(objects):
        m = mats[o["material"]]
        s = shape_xml(o, meshes)
        s += f'<ref id="{xml_id(m.name)}"/>'
        if max(m.emission) > 0:
            if m.two_sided_emission:
                raise Unsupported(f"material {m.name}: two-sided emission")
            s += f'<emitter type="area">{rgb("radiance", m.emission)}</emitter>'
        out.append(s + "</shape>")
    out.append("</scene>")
    with open(os.path.join(out_dir, "scene.xml"), "w") as fh:
        fh.write("\n".join(out) + "\n")
    return os.path.join(out_dir, "scene.xml")


def xml_id(name):
    return "mat-" + "".join(c if c.isalnum() or c in "-_" else "_" for c in name)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene")
    ap.add_argument("out_dir")
    ap.add_argument("--width", type=int)
    ap.add_argument("--height", type=int)
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--mixed", choices=["blend", "plugin"], default="blend")
    a = ap.parse_args()
    try:
        print(convert(a.scene, a.out_dir, a.width, a.height, a.spp, a.mixed))
    except Unsupported as e:
        sys.exit(f"to_mitsuba: {a.scene}: not converted: {e}")


if __name__ == "__main__":
    main()
