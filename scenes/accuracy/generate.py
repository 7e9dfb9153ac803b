#!/usr/bin/env python3
"""Writes the accuracy suite's TOML scenes (scenes/accuracy/*.toml) from one place.

The scenes are plain radcast TOML and are committed; this script is how they were made, so
that a box's six faces, a room's inward walls and the cluttered furnace's random layout are
produced by code that checks its own orientation rather than by hand. Run it from anywhere:

    python3 scenes/accuracy/generate.py

Conventions (radcast's, see `radcast::scene::toml`): a quad's normal is normalize(u x v); a
room's walls face inward, a box's faces outward; emission is radiance, front side only.
"""

import math
import os
import random

HERE = os.path.dirname(os.path.abspath(__file__))


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def add(a, b):
    return tuple(x + y for x, y in zip(a, b))


def dot(a, b):
    return sum(x * y for x, y in zip(a, b))


def scale(a, s):
    return tuple(x * s for x in a)


def fmt(v):
    def num(x):
        x = round(x, 6)
        if x == 0:
            x = 0.0
        return repr(float(x))

    return "[" + ", ".join(num(x) for x in v) + "]"


class Scene:
    def __init__(self, header):
        self.lines = [header.rstrip() + "\n"]

    def raw(self, text):
        self.lines.append(text.rstrip() + "\n")

    def quad(self, origin, u, v, material, name=None, comment=None):
        s = "\n"
        if comment:
            s += f"# {comment}\n"
        s += '[[objects]]\nshape = "quad"\n'
        if name:
            s += f'name = "{name}"\n'
        s += f'material = "{material}"\norigin = {fmt(origin)}\nu = {fmt(u)}\nv = {fmt(v)}\n'
        self.lines.append(s)

    def sphere(self, center, radius, material, name=None):
        s = '\n[[objects]]\nshape = "sphere"\n'
        if name:
            s += f'name = "{name}"\n'
        s += f'material = "{material}"\ncenter = {fmt(center)}\nradius = {radius!r}\n'
        self.lines.append(s)

    def cylinder(self, base, top, radius, material, name=None):
        s = '\n[[objects]]\nshape = "cylinder"\n'
        if name:
            s += f'name = "{name}"\n'
        s += f'material = "{material}"\nbase = {fmt(base)}\ntop = {fmt(top)}\nradius = {radius!r}\n'
        self.lines.append(s)

    def cone(self, base, base_radius, top, top_radius, material, name=None):
        s = '\n[[objects]]\nshape = "cone"\n'
        if name:
            s += f'name = "{name}"\n'
        s += (
            f'material = "{material}"\nbase = {fmt(base)}\nbase_radius = {base_radius!r}\n'
            f"top = {fmt(top)}\ntop_radius = {top_radius!r}\n"
        )
        self.lines.append(s)

    def disc(self, center, normal, radius, material, inner=0.0, name=None):
        s = '\n[[objects]]\nshape = "disc"\n'
        if name:
            s += f'name = "{name}"\n'
        s += f'material = "{material}"\ncenter = {fmt(center)}\nnormal = {fmt(normal)}\nradius = {radius!r}\n'
        if inner:
            s += f"inner_radius = {inner!r}\n"
        self.lines.append(s)

    def box(self, lo, hi, material, name=None):
        """Six outward-facing quads of the axis-aligned box lo..hi (checked)."""
        self._faces(lo, hi, material, name, outward=True)

    def room(self, lo, hi, material, name=None, skip=(), other=None):
        """The inward-facing walls of lo..hi; `skip` names faces left out (-x,+x,-y,+y,-z,+z),
        `other` maps a face to another material."""
        self._faces(lo, hi, material, name, outward=False, skip=skip, other=other or {})

    def _faces(self, lo, hi, material, name, outward, skip=(), other=None):
        dx, dy, dz = (hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
        X, Y, Z = (dx, 0, 0), (0, dy, 0), (0, 0, dz)
        # (label, origin, u, v) with u x v pointing out of the box.
        faces = [
            ("-y", lo, X, Z),
            ("+y", (lo[0], hi[1], lo[2]), Z, X),
            ("-z", lo, Y, X),
            ("+z", (lo[0], lo[1], hi[2]), X, Y),
            ("-x", lo, Z, Y),
            ("+x", (hi[0], lo[1], lo[2]), Y, Z),
        ]
        centre = scale(add(lo, hi), 0.5)
        for label, o, u, v in faces:
            if label in skip:
                continue
            if not outward:
                u, v = v, u
            n = cross(u, v)
            mid = add(o, scale(add(u, v), 0.5))
            side = dot(n, sub(mid, centre))
            assert (side > 0) == outward, (name, label)
            mat = (other or {}).get(label, material)
            self.quad(o, u, v, mat, name=f"{name}{label}" if name else None)

    def write(self, file):
        with open(os.path.join(HERE, file), "w") as f:
            f.write("".join(self.lines))


def camera(eye, target, vfov, exposure=None, up=(0, 1, 0)):
    s = (
        f"[camera]\neye    = {fmt(eye)}\ntarget = {fmt(target)}\nup     = {fmt(up)}\n"
        f"vfov   = {vfov!r}\nwidth  = 256\nheight = 256\n"
    )
    if exposure:
        s += f"exposure = {exposure!r}\n"
    return s


def table(sc, x0, x1, z0, z1, height, top, leg, mat, name):
    """A table: a top box of thickness `top` and four square legs of side `leg`."""
    sc.box((x0, height - top, z0), (x1, height, z1), mat, f"{name}-top")
    for i, (x, z) in enumerate([(x0, z0), (x1 - leg, z0), (x0, z1 - leg), (x1 - leg, z1 - leg)]):
        sc.box((x, 0.0, z), (x + leg, height - top, z + leg), mat, f"{name}-leg{i}")


# ------------------------------------------------------------------ (a) small object shadow
def small_shadow():
    sc = Scene(
        """# Accuracy suite (a): a small object shadowing a large receiver in a big room.
# A diffuse ring (open tube, radius 1, height 0.8) and a ball (radius 0.6) on a 6 x 4 table in
# a 20 x 8 x 20 room lit by one 0.5 x 0.5 ceiling light off to the side (30-40 degrees above
# the objects), so that both shadows fall on the table, towards the camera: the ring's inner
# floor half in shadow and a crescent about 1 wide outside it; the ball's shadow centred about
# (1.6, 2.5, -0.8). What it stresses: element size must follow the light, not the room.
"""
    )
    sc.raw(camera((5.5, 6.5, -8.0), (0.0, 2.3, 0.0), 40.0))
    sc.raw(
        """
[materials.wall]
diffuse = [0.6, 0.6, 0.6]

[materials.floor]
diffuse = [0.45, 0.4, 0.35]

[materials.wood]
diffuse = [0.55, 0.4, 0.25]

[materials.white]
diffuse = [0.8, 0.8, 0.8]

# Irradiance on the table ~ L * 0.25 * 0.67^2 / 7.2^2, table radiance ~ 0.55/pi * that
# ~ 0.00038 L.
[materials.lamp]
emission = [1200.0, 1140.0, 1020.0]
"""
    )
    sc.room((-10.0, 0.0, -10.0), (10.0, 8.0, 10.0), "wall", "room")
    table(sc, -3.0, 3.0, -2.0, 2.0, 2.5, 0.1, 0.15, "wood", "table")
    sc.cylinder((-1.5, 2.5, 0.5), (-1.5, 3.3, 0.5), 1.0, "white", "ring")
    sc.sphere((0.8, 3.1, -0.2), 0.6, "white", "ball")
    # Light on the ceiling, centred at (-6, 7.9, 4) (to the -x/+z side); normal -y (u x v).
    sc.quad((-6.25, 7.9, 3.75), (0.5, 0, 0), (0, 0, 0.5), "lamp", "lamp")
    sc.write("small-shadow.toml")


# ------------------------------------------------------------------ (b) contact shadows
def contact():
    sc = Scene(
        """# Accuracy suite (b): contact shadows. A table on four thin legs (0.05 wide), a chair, a
# ball and a cone resting on the floor of an 8 x 3 x 8 room under one 0.6 x 0.6 ceiling light.
# What it stresses: shadows of thin blockers close to their receiver; dark contact regions.
"""
    )
    sc.raw(camera((3.3, 2.2, -3.6), (0.0, 0.45, 0.2), 50.0))
    sc.raw(
        """
[materials.wall]
diffuse = [0.7, 0.7, 0.7]

[materials.floor]
diffuse = [0.5, 0.45, 0.4]

[materials.wood]
diffuse = [0.5, 0.3, 0.15]

[materials.red]
diffuse = [0.7, 0.15, 0.1]

[materials.blue]
diffuse = [0.1, 0.2, 0.6]

# Floor irradiance under it ~ L * 0.36 / 3^2; floor radiance ~ 0.5/pi * 0.04 L = 0.0064 L.
[materials.lamp]
emission = [60.0, 57.0, 50.0]
"""
    )
    sc.room((-4.0, 0.0, -4.0), (4.0, 3.0, 4.0), "wall", "room", skip=("-y",))
    sc.quad((-4.0, 0.0, -4.0), (0, 0, 8.0), (8.0, 0, 0), "floor", "floor")
    table(sc, -1.0, 1.0, -0.6, 0.6, 0.75, 0.05, 0.05, "wood", "table")
    # Chair: seat 0.45 x 0.45 at 0.45, legs 0.04, a back on the +x side.
    table(sc, 1.25, 1.7, -0.2, 0.25, 0.45, 0.04, 0.04, "wood", "chair")
    # The back dips into the seat (no coplanar faces with it).
    sc.box((1.62, 0.43, -0.18), (1.66, 1.0, 0.23), "wood", "chair-back")
    sc.sphere((-1.5, 0.25, -1.3), 0.25, "red", "ball")
    sc.cone((0.6, 0.0, -1.6), 0.3, (0.6, 0.7, -1.6), 0.0, "blue", "cone")
    sc.quad((-0.3, 2.99, -0.3), (0.6, 0, 0), (0, 0, 0.6), "lamp", "lamp")
    sc.write("contact.toml")


# ------------------------------------------------------------------ (c) two rooms
def two_rooms():
    sc = Scene(
        """# Accuracy suite (c): two rooms joined by a doorway. Room A (x < 0) holds the light, the camera
# is in room B (x > 0). The floor, the ceiling and the two long side walls are each ONE quad
# running from x = -6 to 6, under and through the 0.1-thick shared wall (x in [-0.05, 0.05]),
# as modellers build rooms. The doorway is 1 wide (z in [-0.5, 0.5]) and 2.1 high.
# What it stresses: light leaking through a wall along the elements that straddle it. The
# true image of room B's floor, ceiling and side walls has no light at the foot of the shared
# wall except what comes through the door.
"""
    )
    sc.raw(camera((5.6, 1.6, 2.6), (0.0, 1.2, -0.6), 60.0))
    sc.raw(
        """
[materials.wall]
diffuse = [0.7, 0.7, 0.7]

[materials.floor]
diffuse = [0.5, 0.45, 0.4]

# Room A's floor 2.95 below: radiance there ~ 0.5/pi * L * 0.25 / 9 ~ 0.0045 L.
[materials.lamp]
emission = [800.0, 760.0, 680.0]
"""
    )
    lo, hi = (-6.0, 0.0, -3.0), (6.0, 3.0, 3.0)
    sc.room(lo, hi, "wall", "shell", skip=("-y",))
    sc.quad((-6.0, 0.0, -3.0), (0, 0, 6.0), (12.0, 0, 0), "floor", "floor")
    # The shared wall: two faces (x = -0.05 facing -x, x = +0.05 facing +x), each three pieces
    # around the door, plus the door's jambs and head.
    for x, sgn in ((-0.05, -1), (0.05, 1)):
        for z0, z1 in ((-3.0, -0.5), (0.5, 3.0)):
            u, v = (0, 3.0, 0), (0, 0, z1 - z0)
            if sgn < 0:
                u, v = v, u
            sc.quad((x, 0.0, z0), u, v, "wall")
        u, v = (0, 0.9, 0), (0, 0, 1.0)
        if sgn < 0:
            u, v = v, u
        sc.quad((x, 2.1, -0.5), u, v, "wall")
    # Jambs: at z = -0.5 facing +z (into the door), at z = 0.5 facing -z; head at y = 2.1 facing -y.
    sc.quad((-0.05, 0.0, -0.5), (0.1, 0, 0), (0, 2.1, 0), "wall", "jamb-a")
    sc.quad((-0.05, 0.0, 0.5), (0, 2.1, 0), (0.1, 0, 0), "wall", "jamb-b")
    sc.quad((-0.05, 2.1, -0.5), (0.1, 0, 0), (0, 0, 1.0), "wall", "door-head")
    # A box in room B so that the door's light lands on something.
    sc.box((1.2, 0.0, -1.6), (2.0, 0.8, -0.8), "wall", "crate")
    # The light: 0.5 x 0.5 on room A's ceiling, facing down.
    sc.quad((-3.25, 2.95, -0.25), (0.5, 0, 0), (0, 0, 0.5), "lamp", "lamp")
    sc.write("two-rooms.toml")


# ------------------------------------------------------------------ (d) glossy
def glossy():
    sc = Scene(
        """# Accuracy suite (d): glossy plastic and rough metal at three roughnesses (GGX alpha 0.05,
# 0.15, 0.3). Front row: plastic (red diffuse 0.5 + grey specular 0.4, two rough lobes); back
# row: copper-coloured metal (specular only, one lobe). In a 6 x 4 x 6 room lit by one ceiling
# light and one small wall light (two highlights). What it stresses: the final render's glossy
# lobes (variance, energy) and the diffuse part under a glossy lobe.
"""
    )
    sc.raw(camera((0.0, 2.2, -3.8), (0.0, 0.5, 0.3), 50.0))
    sc.raw(
        """
[materials.wall]
diffuse = [0.6, 0.6, 0.6]

[materials.floor]
diffuse = [0.35, 0.35, 0.4]
"""
    )
    for a in (0.05, 0.15, 0.3):
        tag = f"{int(round(a * 100)):02d}"
        sc.raw(
            f"""
[materials.plastic-{tag}]
diffuse = [0.5, 0.1, 0.1]
specular = [0.4, 0.4, 0.4]
roughness = {a!r}

[materials.metal-{tag}]
specular = [0.95, 0.64, 0.54]
roughness = {a!r}
"""
        )
    sc.raw(
        """
[materials.lamp]
emission = [50.0, 48.0, 44.0]

[materials.spot]
emission = [200.0, 200.0, 200.0]
"""
    )
    sc.room((-4.0, 0.0, -4.0), (4.0, 4.0, 4.0), "wall", "room", skip=("-y",))
    sc.quad((-4.0, 0.0, -4.0), (0, 0, 8.0), (8.0, 0, 0), "floor", "floor")
    for i, a in enumerate((0.05, 0.15, 0.3)):
        tag = f"{int(round(a * 100)):02d}"
        x = -1.4 + 1.4 * i
        sc.sphere((x, 0.5, -0.4), 0.5, f"plastic-{tag}", f"plastic-{tag}")
        sc.sphere((x, 0.5, 1.0), 0.5, f"metal-{tag}", f"metal-{tag}")
    sc.quad((-0.5, 3.99, -0.5), (1.0, 0, 0), (0, 0, 1.0), "lamp", "lamp")
    # Small wall light on the x = -4 wall (image right), facing +x.
    sc.quad((-3.99, 1.6, 0.0), (0, 0.3, 0), (0, 0, 0.3), "spot", "spot")
    sc.write("glossy.toml")


# ------------------------------------------------------------------ (e) mixed
def mixed():
    sc = Scene(
        """# Accuracy suite (e): a mixed diffuse + specular + transmissive material. A sphere of
# diffuse [0.35, 0.2, 0.1] + specular 0.15 + transmission 0.45 (ior 1.5, smooth) beside a
# plain glass sphere and a diffuse sphere, in a 4 x 3 x 4 box lit by one ceiling light.
# What it stresses: the diffuse part of a mixed material (the radiosity must light it) under
# a smooth mirror and a dielectric lobe, and the caustic it throws on the floor.
"""
    )
    sc.raw(camera((0.0, 1.6, -3.6), (0.0, 0.6, 0.3), 45.0))
    sc.raw(
        """
[materials.wall]
diffuse = [0.65, 0.65, 0.65]

[materials.red]
diffuse = [0.6, 0.1, 0.08]

[materials.green]
diffuse = [0.12, 0.45, 0.1]

[materials.mixed]
diffuse = [0.35, 0.2, 0.1]
specular = [0.15, 0.15, 0.15]
transmission = [0.45, 0.45, 0.45]
ior = 1.5

[materials.glass]
transmission = [1.0, 1.0, 1.0]
ior = 1.5

[materials.chalk]
diffuse = [0.7, 0.7, 0.7]

[materials.lamp]
emission = [30.0, 28.0, 24.0]
"""
    )
    sc.room((-2.0, 0.0, -4.0), (2.0, 3.0, 2.0), "wall", "room", other={"-x": "red", "+x": "green"})
    sc.sphere((0.0, 0.6, 0.3), 0.6, "mixed", "mixed")
    sc.sphere((-1.2, 0.45, -0.6), 0.45, "glass", "glass")
    sc.sphere((1.2, 0.45, -0.4), 0.45, "chalk", "chalk")
    sc.quad((-0.5, 2.99, -0.3), (1.0, 0, 0), (0, 0, 1.0), "lamp", "lamp")
    sc.write("mixed.toml")


# ------------------------------------------------------------------ (f) indirect
def indirect():
    sc = Scene(
        """# Accuracy suite (f): a room lit only indirectly. A 0.8 x 0.3 light near the ceiling faces
# the +x wall from 0.4 away, hidden from the camera and the room by a baffle (a 1.6 x 0.8
# panel between it and the room). Everything the camera sees is lit by the wall's reflection
# (and the ceiling near it). What it stresses: a scene where the whole image is interreflection
# (a path tracer's worst case, radiosity's best).
"""
    )
    sc.raw(camera((-2.6, 1.5, -2.6), (1.0, 1.1, 0.8), 60.0))
    sc.raw(
        """
[materials.wall]
diffuse = [0.75, 0.75, 0.75]

[materials.floor]
diffuse = [0.5, 0.4, 0.3]

[materials.sofa]
diffuse = [0.2, 0.3, 0.6]

[materials.lamp]
emission = [300.0, 280.0, 240.0]
"""
    )
    sc.room((-3.0, 0.0, -3.0), (3.0, 3.0, 3.0), "wall", "room", skip=("-y",))
    sc.quad((-3.0, 0.0, -3.0), (0, 0, 6.0), (6.0, 0, 0), "floor", "floor")
    # Light at x = 2.6 facing +x (u x v = +x), y in [2.35, 2.65], z in [-0.4, 0.4].
    sc.quad((2.6, 2.35, -0.4), (0, 0.3, 0), (0, 0, 0.8), "lamp", "lamp")
    # Baffle: a thin box at x in [2.45, 2.5], y in [2.1, 2.9], z in [-0.8, 0.8].
    sc.box((2.45, 2.1, -0.8), (2.5, 2.9, 0.8), "wall", "baffle")
    # Some furniture to shadow the bounce light.
    sc.box((-0.5, 0.0, 1.4), (1.5, 0.45, 2.4), "sofa", "sofa")
    sc.box((-0.5, 0.45, 2.2), (1.5, 0.9, 2.4), "sofa", "sofa-back")
    sc.cylinder((0.8, 0.0, -0.6), (0.8, 0.5, -0.6), 0.35, "wall", "stool")
    sc.disc((0.8, 0.5, -0.6), (0, 1, 0), 0.35, "wall", name="stool-top")
    sc.write("indirect.toml")


# ------------------------------------------------------------------ (g) big caustic
def caustic_big():
    sc = Scene(
        """# Accuracy suite (g): the caustic of a mirror ring in a room far larger than it. The ring of
# scenes/ring.toml (radius 1, height 0.8, mirror 0.9) and its low light (a disc of radius 0.3,
# 8 away, 25 degrees up), but on the floor of a 24 x 8 x 24 room instead of an 8 x 8 table.
# What it stresses: particle placement and element sizes when the caustic is 1/1000 of the
# scene's area; the ring's shadow.
"""
    )
    sc.raw(camera((1.9445, 4.0891, -3.168), (0.0, 0.2, 0.2), 35.0))
    sc.raw(
        """
[materials.floor]
diffuse = [0.6, 0.6, 0.6]

[materials.wall]
diffuse = [0.4, 0.4, 0.45]

[materials.metal]
specular = [0.9, 0.9, 0.9]

# As in ring.toml: the directly lit floor has radiance ~ 0.6.
[materials.lamp]
emission = [1800.0, 1650.0, 1400.0]
"""
    )
    sc.room((-12.0, 0.0, -12.0), (12.0, 8.0, 12.0), "wall", "room", skip=("-y",))
    sc.quad((-12.0, 0.0, -12.0), (0, 0, 24.0), (24.0, 0, 0), "floor", "floor")
    sc.cylinder((0.0, 0.0, 0.0), (0.0, 0.8, 0.0), 1.0, "metal", "ring")
    sc.disc((0.0, 3.3809, -7.2505), (0.0, -0.3911, 0.9204), 0.3, "lamp", name="lamp")
    sc.write("caustic-big.toml")


# ------------------------------------------------------------------ (h) cluttered furnace
def furnace_clutter():
    rng = random.Random(22)
    lo, hi = -5.0, 5.0
    eye = (0.0, 0.0, -3.8)
    placed = []  # (centre, bounding radius)
    spheres, boxes = [], []
    gap = 0.05

    def fits(c, r):
        if any(c[k] - r < lo + gap or c[k] + r > hi - gap for k in range(3)):
            return False
        if math.dist(c, eye) < r + 1.0:
            return False
        return all(math.dist(c, c2) > r + r2 + gap for c2, r2 in placed)

    while len(boxes) < 25:
        half = tuple(rng.uniform(0.2, 0.6) for _ in range(3))
        c = tuple(rng.uniform(lo, hi) for _ in range(3))
        r = math.sqrt(sum(h * h for h in half))
        if fits(c, r):
            placed.append((c, r))
            boxes.append((sub(c, half), add(c, half)))
    while len(spheres) < 40:
        r = rng.uniform(0.2, 0.7)
        c = tuple(rng.uniform(lo, hi) for _ in range(3))
        if fits(c, r):
            placed.append((c, r))
            spheres.append((c, r))
    sc = Scene(
        """# Accuracy suite (h): a closed diffuse furnace with clutter. A 10 x 10 x 10 box (walls facing
# in) holding 40 spheres and 25 boxes (faces out), all of one material: diffuse 0.5 and
# emission 1 on every front side, the only side any ray can meet. Known answer: every pixel
# is L_e / (1 - rho) = 2.0 in every channel. Layout: generate.py, random seed 22, no two
# objects closer than 0.05, none within 1 of the eye.
# What it stresses: visibility between many partly blocked elements (any leak or loss shows
# as a pixel off 2).
"""
    )
    sc.raw(camera(eye, (0.3, 0.2, 0.0), 70.0, exposure=0.5))
    sc.raw(
        """
[materials.furnace]
diffuse = [0.5, 0.5, 0.5]
emission = [1.0, 1.0, 1.0]
"""
    )
    sc.room((lo, lo, lo), (hi, hi, hi), "furnace", "wall")
    for i, (a, b) in enumerate(boxes):
        sc.box(a, b, "furnace", f"box{i}")
    for i, (c, r) in enumerate(spheres):
        sc.sphere(c, round(r, 4), "furnace", f"ball{i}")
    sc.write("furnace-clutter.toml")


# ------------------------------------------------------------------ (i) MGF interior
class Mgf:
    """Writes MGF 2.0 text: named vertices, faces, spheres, cylinders, cones and rings."""

    def __init__(self, header):
        self.out = [header.rstrip() + "\n"]
        self.n = 0

    def raw(self, text):
        self.out.append(text.rstrip() + "\n")

    def vertex(self, p, normal=None):
        self.n += 1
        name = f"v{self.n}"
        s = f"v {name} =\n\tp {p[0]:.6g} {p[1]:.6g} {p[2]:.6g}\n"
        if normal:
            s += f"\tn {normal[0]:.6g} {normal[1]:.6g} {normal[2]:.6g}\n"
        self.out.append(s)
        return name

    def face(self, pts):
        names = [self.vertex(p) for p in pts]
        self.out.append("f " + " ".join(names) + "\n")

    def quad(self, o, u, v):
        # Counter-clockwise seen from the front: o, o+u, o+u+v, o+v (normal u x v).
        self.face([o, add(o, u), add(add(o, u), v), add(o, v)])

    def box(self, lo, hi, outward=True, skip=()):
        dx, dy, dz = (hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2])
        X, Y, Z = (dx, 0, 0), (0, dy, 0), (0, 0, dz)
        faces = [
            ("-y", lo, X, Z),
            ("+y", (lo[0], hi[1], lo[2]), Z, X),
            ("-z", lo, Y, X),
            ("+z", (lo[0], lo[1], hi[2]), X, Y),
            ("-x", lo, Z, Y),
            ("+x", (hi[0], lo[1], lo[2]), Y, Z),
        ]
        centre = scale(add(lo, hi), 0.5)
        for label, o, u, v in faces:
            if label in skip:
                continue
            if not outward:
                u, v = v, u
            mid = add(o, scale(add(u, v), 0.5))
            assert (dot(cross(u, v), sub(mid, centre)) > 0) == outward
            self.quad(o, u, v)

    def write(self, file):
        with open(os.path.join(HERE, file), "w") as f:
            f.write("".join(self.out))


def mgf_room():
    m = Mgf(
        """# A small furnished living room for radcast's accuracy suite (scenes/accuracy/mgf-room.toml).
# Written by scenes/accuracy/generate.py. Units: metres. Uses only: m (c, rd, rs, ed), v (p, n),
# f, sph, cyl, cone, ring; no xf. Faces are counter-clockwise seen from their front.
m plaster =
	c
	rd 0.7
m ceiling_paint =
	c
	rd 0.8
m oak_floor =
	c
	rd 0.3
	c
	rs 0.05 0.1
m walnut =
	c
	rd 0.25
m sofa_fabric =
	c
	rd 0.5
m rug_wool =
	c
	rd 0.5
m brass =
	c
	rd 0.4
m globe =
	c
	ed 500
"""
    )
    # Room 5 (x) x 2.6 (y) x 4 (z), walls facing in.
    m.raw("o room\nm plaster")
    m.box((0.0, 0.0, 0.0), (5.0, 2.6, 4.0), outward=False, skip=("-y", "+y"))
    m.raw("m oak_floor")
    m.quad((0.0, 0.0, 0.0), (0, 0, 4.0), (5.0, 0, 0))
    m.raw("m ceiling_paint")
    m.quad((0.0, 2.6, 0.0), (5.0, 0, 0), (0, 0, 4.0))
    m.raw("o\no table\nm walnut")
    # Coffee table: top 1.2 x 0.04 x 0.6 at 0.45, four 0.05 legs.
    x0, x1, z0, z1, h = 1.9, 3.1, 1.6, 2.2, 0.45
    m.box((x0, h - 0.04, z0), (x1, h, z1))
    for x, z in [(x0, z0), (x1 - 0.05, z0), (x0, z1 - 0.05), (x1 - 0.05, z1 - 0.05)]:
        m.box((x, 0.0, z), (x + 0.05, h - 0.04, z + 0.05))
    m.raw("o\no sofa\nm sofa_fabric")
    # Sofa against the +z wall: seat, back, two arms.
    m.box((1.3, 0.0, 3.1), (3.7, 0.42, 3.95))
    m.box((1.3, 0.42, 3.7), (3.7, 0.85, 3.95))
    m.box((1.05, 0.0, 3.1), (1.3, 0.62, 3.95))
    m.box((3.7, 0.0, 3.1), (3.95, 0.62, 3.95))
    m.raw("o\no rug\nm rug_wool")
    c = m.vertex((2.5, 0.005, 2.0), normal=(0, 1, 0))
    m.raw(f"ring {c} 0 1.3")
    m.raw("o\no floor_lamp\nm brass")
    # A floor lamp by the sofa: a stem, a cone shade open at both ends, a base disc.
    b = m.vertex((4.4, 0.0, 3.4), normal=(0, 1, 0))
    t = m.vertex((4.4, 1.45, 3.4))
    m.raw(f"cyl {b} 0.02 {t}")
    d = m.vertex((4.4, 0.01, 3.4), normal=(0, 1, 0))
    m.raw(f"ring {d} 0 0.18")
    s0 = m.vertex((4.4, 1.4, 3.4))
    s1 = m.vertex((4.4, 1.7, 3.4))
    m.raw(f"cone {s0} 0.25 {s1} 0.12")
    m.raw("m globe")
    g = m.vertex((4.4, 1.5, 3.4))
    m.raw(f"sph {g} 0.08")
    m.raw("o\no pendant\nm brass")
    top = m.vertex((2.5, 2.6, 2.0))
    bot = m.vertex((2.5, 2.25, 2.0))
    m.raw(f"cyl {top} 0.01 {bot}")
    m.raw("m globe")
    g = m.vertex((2.5, 2.1, 2.0))
    m.raw(f"sph {g} 0.15")
    m.raw("o")
    m.write("living-room.mgf")

    sc = Scene(
        """# Accuracy suite (i): an MGF interior. living-room.mgf (written by generate.py) imported
# whole: a 5 x 2.6 x 4 room with a glossy oak floor (MGF rd 0.3 + rs 0.05 alpha 0.1), a coffee
# table on thin legs, a sofa, a round rug (MGF ring), a floor lamp (cyl, cone shade, a globe)
# and a pendant globe; the globes emit (MGF ed 500 lm/m^2: radiance 500/pi, outward only).
# The sofa and the rug take TOML materials through [import.materials] (MGF colours here are
# all neutral, so the TOML gives them colour).
# What it stresses: the MGF path (faces, ring, cone, curved emitters), furniture contact
# shadows, a hidden-ish light inside a shade, and one glossy lobe in a big receiver.
"""
    )
    sc.raw(camera((0.4, 1.6, 0.3), (3.0, 0.7, 2.8), 60.0, exposure=0.5))
    sc.raw(
        """
[materials.sofa]
diffuse = [0.15, 0.25, 0.55]

[materials.rug]
diffuse = [0.6, 0.2, 0.12]

[[import]]
file = "living-room.mgf"
[import.materials]
sofa_fabric = "sofa"
rug_wool = "rug"
"""
    )
    sc.write("mgf-room.toml")


if __name__ == "__main__":
    small_shadow()
    contact()
    two_rooms()
    glossy()
    mixed()
    indirect()
    caustic_big()
    furnace_clutter()
    mgf_room()
