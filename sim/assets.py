"""Unfamiliar objects: smooth-shaded meshes with physical albedos, one PyBullet body each.

An object kind builds a list of parts in the object's frame (x forward, y left, z up, origin
on the ground at its centre). A part is a :class:`MeshPart` — a :class:`~parce_bench.sim.
meshes.Mesh` and a :class:`Material` from :data:`MATERIALS` — or, for third-party kinds, a
primitive :class:`Part` (box, sphere, capsule, cylinder) that is meshed the same way.
:func:`spawn_object` turns the parts into ONE static multi-body: one link per colliding part
(its mesh, and its convex hull for collisions) and one visual-only link per material of the
surface details, so the segmentation buffer names every pixel of the object with that body's
id.

Kinds come in variants (the astronaut's poses, the ladder's types). A placement picks its
variant from a hash of its own ``(kind, x, y, yaw, scale)`` unless one is given
(:func:`placement_variant`), so a scenario or a generated image is the same on every run.

Two sets of kinds: :data:`MAIN_KINDS` (astronaut, habitat, ladder) make the OOD training-free
test data and the scenarios; :data:`NOVEL_KINDS` (lander, rover) are held out — nothing is
built, fitted, tuned or calibrated on them; they only make the separate 'novel' OOD set
(:meth:`parce_bench.sim.dataset.DatasetGenerator.novel_images`).

Every albedo and dimension has its source in ``docs/objects.md`` ("Obstacles"). Albedos are
linear reflectances in [0, 1] (the renderer multiplies them by the light), not display
colours. Add a kind with :func:`register_object`::

    register_object("rock_pile", lambda: [Part("sphere", (0.6,), (0, 0, 0.3), GRAY)])
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import pybullet as p

from parce_bench.camera import DEFAULT_IMAGE_SIZE
from parce_bench.errors import unknown_name_message
from parce_bench.sim import meshes as m
from parce_bench.sim.meshes import Mesh

Color = tuple[float, float, float, float]


# --- materials ------------------------------------------------------------------------------
@dataclass(frozen=True)
class Material:
    """A surface's reflectance.

    Attributes:
        name: key in :data:`MATERIALS`.
        albedo: linear diffuse reflectance (R, G, B) in [0, 1] — what the renderer's
            ``rgbaColor`` multiplies the light by.
        specular: linear specular reflectance at normal incidence, kept for renderers that
            use it (TinyRenderer has one global specular coefficient and ignores per-shape
            ``specularColor``; measured: identical pixels for any value).
        source: where the numbers come from (details in docs/objects.md).
    """

    name: str
    albedo: tuple[float, float, float]
    specular: tuple[float, float, float] = (0.0, 0.0, 0.0)
    source: str = ""

    def __post_init__(self) -> None:
        if not all(0.0 <= a <= 1.0 for a in (*self.albedo, *self.specular)):
            raise ValueError(f"material '{self.name}': reflectances must lie in [0, 1].")

    @property
    def rgba(self) -> Color:
        return (*self.albedo, 1.0)


#: Physical albedos (linear). Sources: docs/objects.md, "Materials".
MATERIALS: dict[str, Material] = {
    material.name: material
    for material in (
        Material(
            "eva_suit",
            (0.85, 0.85, 0.85),
            source="EMU/xEMU outer layer Ortho-fabric, white, albedo ≈ 0.85 (issue 30)",
        ),
        Material(
            "suit_grey",
            (0.35, 0.35, 0.35),
            source="grey boots and gloves (silicone-coated palms, soles): 0.3–0.4 (issue 30)",
        ),
        Material(
            "gold_visor",
            (1.0, 0.766, 0.336),
            specular=(1.0, 0.766, 0.336),
            source="24-karat gold sun visor: gold's normal-incidence reflectance, linear "
            "(1.000, 0.766, 0.336) (Akenine-Möller et al., Real-Time Rendering 4th ed., "
            "Table 9.2)",
        ),
        Material(
            "aluminium",
            (0.64, 0.65, 0.66),
            specular=(0.91, 0.92, 0.92),
            source="brushed / clear-anodised aluminium 0.6–0.7 (issue 30), tinted as "
            "aluminium's F0 (0.913, 0.922, 0.924) (Real-Time Rendering Table 9.2); "
            "polished Al solar absorptance 0.24 (Fortescue et al., Table 11.3)",
        ),
        Material(
            "mli_kapton",
            (0.62, 0.42, 0.12),
            source="aluminised Kapton, Kapton outside: solar absorptance 0.40 → reflectance "
            "0.60 (Fortescue et al., Spacecraft Systems Engineering, Table 11.3); amber "
            "because Kapton absorbs blue (split estimated, see docs/objects.md)",
        ),
        Material(
            "white_paint",
            (0.74, 0.74, 0.73),
            source="white silicone paint: solar absorptance 0.26 → 0.74 (Fortescue et al., "
            "Table 11.3)",
        ),
        Material(
            "radiator_white",
            (0.88, 0.88, 0.87),
            source="white silicate paint (Z-93 type radiator): absorptance 0.12 → 0.88 "
            "(Fortescue et al., Table 11.3)",
        ),
        Material(
            "solar_cell",
            (0.04, 0.05, 0.12),
            specular=(0.04, 0.04, 0.04),
            source="GaAs cells under cover glass: absorptance 0.88 (Fortescue et al., Table "
            "11.3) → ≤ 0.12 reflected, about half of it the glass's specular 4 %; diffuse "
            "0.05–0.1, dark blue (issue 30)",
        ),
        Material(
            "window",
            (0.04, 0.04, 0.05),
            specular=(0.04, 0.04, 0.04),
            source="glass pane before a dark cabin: Fresnel reflectance of n = 1.5 at normal "
            "incidence, ((n−1)/(n+1))² = 0.04",
        ),
    )
}

#: Colours for primitive :class:`Part` lists of third-party kinds (RGBA of the materials).
WHITE: Color = MATERIALS["eva_suit"].rgba
GRAY: Color = MATERIALS["suit_grey"].rgba
GOLD: Color = MATERIALS["gold_visor"].rgba
SILVER: Color = MATERIALS["aluminium"].rgba
BLUE: Color = MATERIALS["solar_cell"].rgba
#: Display colours with no physical source, kept for third-party kinds and colour tests.
ORANGE: Color = (0.95, 0.45, 0.08, 1.0)
YELLOW: Color = (0.95, 0.8, 0.1, 1.0)


# --- parts ----------------------------------------------------------------------------------
@dataclass(frozen=True)
class MeshPart:
    """A mesh in the object frame with its material.

    Attributes:
        mesh: vertices in the object frame (m).
        material: a :class:`Material` (use :data:`MATERIALS`).
        collide: give the part a convex-hull collision shape (off for surface details —
            visor, windows, foil patches — that lie on a part that collides already).
    """

    mesh: Mesh
    material: Material
    collide: bool = True

    def to_mesh(self) -> Mesh:
        return self.mesh


@dataclass(frozen=True)
class Part:
    """A primitive part (for third-party kinds; the built-in kinds use :class:`MeshPart`).

    Attributes:
        shape: "box" (size = half extents x, y, z), "sphere" (radius,), "capsule" or
            "cylinder" (radius, length) along the part's z axis (a capsule's length excludes
            its caps, as PyBullet's).
        size: see ``shape``.
        position: centre in the object frame (m).
        color: RGBA; read as a linear albedo.
        rotation_deg: roll, pitch, yaw of the part in the object frame.
    """

    shape: str
    size: tuple[float, ...]
    position: tuple[float, float, float]
    color: Color
    rotation_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def material(self) -> Material:
        return Material("custom", tuple(float(c) for c in self.color[:3]), source="kind author")

    @property
    def collide(self) -> bool:
        """Primitive parts always collide (as the boxes of the first simulator did)."""
        return True

    def to_mesh(self) -> Mesh:
        if self.shape == "box":
            local = m.box(self.size)
        elif self.shape == "sphere":
            local = m.ellipsoid((self.size[0],) * 3)
        elif self.shape == "capsule":
            radius, length = self.size
            local = m.capsule(radius, length + 2 * radius).transformed(
                translation=(0, 0, -length / 2 - radius)
            )
        elif self.shape == "cylinder":
            local = m.cylinder(*self.size)
        else:
            raise ValueError(
                f"Unknown part shape '{self.shape}'; use box, sphere, capsule or cylinder."
            )
        rotation = np.array(p.getMatrixFromQuaternion(_quaternion(self.rotation_deg)))
        return local.transformed(rotation.reshape(3, 3), self.position)


AnyPart = MeshPart | Part


def _quaternion(rotation_deg: Sequence[float]) -> tuple[float, ...]:
    return p.getQuaternionFromEuler([float(np.radians(a)) for a in rotation_deg])


def _part(mesh: Mesh, material: str, collide: bool = True) -> MeshPart:
    return MeshPart(mesh, MATERIALS[material], collide)


def _ground(parts: list[MeshPart]) -> list[MeshPart]:
    """Shift the parts so that the lowest vertex touches the ground (z = 0)."""
    low = min(float(part.mesh.vertices[:, 2].min()) for part in parts)
    return [
        MeshPart(part.mesh.transformed(translation=(0, 0, -low)), part.material, part.collide)
        for part in parts
    ]


def _limb(start, end, r_start: float, r_end: float, segments: int = 12) -> Mesh:
    """A tapered capsule whose end spheres are centred on the two joints."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    direction = (end - start) / np.linalg.norm(end - start)
    length = float(np.linalg.norm(end - start)) + r_start + r_end
    return m.place_between(
        m.capsule(r_start, length, segments, top_radius=r_end),
        start - r_start * direction,
        end + r_end * direction,
    )


def _pitched(angle_deg: float) -> np.ndarray:
    """Unit vector hanging down (−z) swung forward (+x) by ``angle_deg``."""
    a = np.radians(angle_deg)
    return np.array([np.sin(a), 0.0, -np.cos(a)])


# --- astronaut ------------------------------------------------------------------------------
@dataclass(frozen=True)
class SuitDimensions:
    """A suited astronaut, metres. Sources: docs/objects.md, "Astronaut".

    Segment lengths are Drillis & Contini's fractions of stature (Winter, Biomechanics and
    Motor Control of Human Movement, Fig. 4.1) of a 50th-percentile man; limb radii are the
    suit's, estimated from photographs with the helmet's width as the scale.
    """

    stature: float = 1.76  # 50th-percentile US male (ANSUR II ≈ 1.755 m)
    boot_sole: float = 0.04  # lunar boot sole lifts the wearer (estimate)
    hip_height: float = 0.530  # × stature, hip joint
    shoulder_height: float = 0.818  # × stature
    shoulder_width: float = 0.259  # × stature, biacromial
    hip_width: float = 0.191  # × stature
    thigh: float = 0.245  # × stature, hip → knee
    shank: float = 0.246  # × stature, knee → ankle
    upper_arm: float = 0.186  # × stature
    forearm: float = 0.146  # × stature
    hand: float = 0.108  # × stature
    foot: float = 0.152  # × stature
    helmet_radius: float = 0.165  # Apollo bubble 27.9 cm wide (NASM A19730812000) + visor shell
    helmet_centre: float = 0.93  # × stature: the bubble sits over the head, centre near the eyes
    torso_half: tuple[float, float, float] = (0.15, 0.26, 0.25)  # hard upper torso
    plss_half: tuple[float, float, float] = (0.127, 0.229, 0.33)  # Apollo PLSS 26×18×10 in
    thigh_radius: tuple[float, float] = (0.105, 0.085)  # suited, hip → knee
    shank_radius: tuple[float, float] = (0.085, 0.07)
    arm_radius: tuple[float, float] = (0.075, 0.065)
    forearm_radius: tuple[float, float] = (0.065, 0.055)


@dataclass(frozen=True)
class Pose:
    """Joint angles (degrees) of the astronaut; flexion positive, forward swing positive.

    hip/knee/shoulder/elbow are (left, right); shoulder_out abducts the arm sideways;
    torso_pitch leans the upper body forward about the hips.
    """

    hip: tuple[float, float] = (0.0, 0.0)
    knee: tuple[float, float] = (0.0, 0.0)
    shoulder: tuple[float, float] = (10.0, 10.0)
    shoulder_out: tuple[float, float] = (15.0, 15.0)
    elbow: tuple[float, float] = (20.0, 20.0)
    torso_pitch: float = 0.0


#: The astronaut's poses. Pressurised suits hold the arms a little out and bent at rest
#: (Apollo surface photographs); the stride, kneel and reach are the ones seen in EVA footage.
ASTRONAUT_POSES: dict[str, Pose] = {
    "standing": Pose(),
    "walking": Pose(
        hip=(25.0, -20.0), knee=(10.0, 30.0), shoulder=(-15.0, 20.0), elbow=(15.0, 30.0)
    ),
    "kneeling": Pose(
        hip=(85.0, 0.0),
        knee=(85.0, 90.0),
        shoulder=(55.0, 45.0),
        elbow=(35.0, 40.0),
        torso_pitch=20.0,
    ),
    "arm_raised": Pose(shoulder=(160.0, 10.0), shoulder_out=(10.0, 15.0), elbow=(10.0, 20.0)),
}


def astronaut(pose: str = "standing", dims: SuitDimensions | None = None) -> list[MeshPart]:
    """An astronaut in an EVA suit facing +x: white suit and PLSS backpack, helmet with a
    gold visor, grey boots and gloves, in one of :data:`ASTRONAUT_POSES`."""
    d = dims or SuitDimensions()
    q = ASTRONAUT_POSES[pose]
    s = d.stature
    hip_z = d.hip_height * s + d.boot_sole
    pelvis = np.array([0.0, 0.0, hip_z])
    # The upper body turns about the hip axis by torso_pitch (forward lean).
    lean = m.rotation_y(q.torso_pitch)

    def upper(point) -> np.ndarray:
        return pelvis + lean @ np.asarray(point, float)

    parts: list[MeshPart] = []
    up_shoulder = d.shoulder_height * s + d.boot_sole - hip_z
    torso_centre = (0.0, 0.0, up_shoulder - d.torso_half[2] + 0.06)
    parts.append(
        _part(m.rounded_box(d.torso_half, 0.09).transformed(lean, upper(torso_centre)), "eva_suit")
    )
    parts.append(  # lower torso / brief
        _part(m.ellipsoid((0.15, 0.19, 0.16)).transformed(lean, upper((0, 0, 0.04))), "eva_suit")
    )
    plss_centre = (-(d.torso_half[0] + d.plss_half[0]), 0.0, up_shoulder - d.plss_half[2] + 0.12)
    parts.append(
        _part(m.rounded_box(d.plss_half, 0.05).transformed(lean, upper(plss_centre)), "eva_suit")
    )
    rcu = m.rounded_box((0.05, 0.11, 0.06), 0.02)  # chest control unit
    rcu_centre = (d.torso_half[0] + 0.04, 0.0, up_shoulder - 0.2)
    parts.append(_part(rcu.transformed(lean, upper(rcu_centre)), "suit_grey"))
    helmet_centre = upper((0.02, 0.0, d.helmet_centre * s + d.boot_sole - hip_z))
    r = d.helmet_radius
    parts.append(_part(m.ellipsoid((r, r * 0.97, r)).transformed(lean, helmet_centre), "eva_suit"))
    visor = m.spherical_cap(r * 1.04, 55.0, 118.0, -62.0, 62.0, segments=20)
    parts.append(_part(visor.transformed(lean, helmet_centre), "gold_visor", collide=False))
    for side, k in ((1.0, 0), (-1.0, 1)):
        # Legs (in the pelvis frame: they do not lean with the torso).
        hip = pelvis + np.array([0.0, side * d.hip_width * s / 2, 0.0])
        knee = hip + d.thigh * s * _pitched(q.hip[k])
        shank_pitch = q.hip[k] - q.knee[k]
        ankle = knee + d.shank * s * _pitched(shank_pitch)
        parts.append(_part(_limb(hip, knee, *d.thigh_radius), "eva_suit"))
        parts.append(_part(_limb(knee, ankle, *d.shank_radius), "eva_suit"))
        # The boot points forward, perpendicular to the shank, its heel under the ankle.
        foot_axis = m.rotation_y(shank_pitch)
        boot_half = (d.foot * s / 2 + 0.02, 0.065, 0.06)
        boot_centre = ankle + foot_axis @ np.array([boot_half[0] - 0.07, 0.0, -0.03])
        boot = m.rounded_box(boot_half, 0.03).transformed(foot_axis, boot_centre)
        parts.append(_part(boot, "suit_grey"))
        # Arms: hanging down, swung forward by shoulder, out to the side by shoulder_out.
        out = m.rotation_x(side * q.shoulder_out[k])
        shoulder = upper((0.0, side * d.shoulder_width * s / 2, up_shoulder))
        elbow = shoulder + d.upper_arm * s * (lean @ out @ _pitched(q.shoulder[k]))
        forearm_dir = lean @ out @ _pitched(q.shoulder[k] + q.elbow[k])
        wrist = elbow + d.forearm * s * forearm_dir
        parts.append(_part(_limb(shoulder, elbow, *d.arm_radius), "eva_suit"))
        parts.append(_part(_limb(elbow, wrist, *d.forearm_radius), "eva_suit"))
        glove = m.ellipsoid((0.045, 0.05, d.hand * s / 2), segments=12)
        glove_rot = m.rotation_between((0, 0, -1), forearm_dir)
        centre = wrist + forearm_dir * (d.hand * s / 2 - 0.01)
        parts.append(_part(glove.transformed(glove_rot, centre), "suit_grey"))
    return _ground(parts)


# --- habitat --------------------------------------------------------------------------------
@dataclass(frozen=True)
class HabitatDimensions:
    """A surface habitat module lying along y, metres. Sources: docs/objects.md, "Habitat".

    The pressure vessel is the HALO / Cygnus-derived minimal habitation module, 6.1 m long and
    3.0 m across; the rest (legs, array) is sized from first principles there.
    """

    length: float = 6.1
    radius: float = 1.5
    dome: float = 0.6  # each elliptical end dome's depth
    clearance: float = 0.3  # hull bottom above the ground: below a rover's deck (Husky 0.39 m)
    leg_radius: float = 0.06
    pad_radius: float = 0.25
    array_half: tuple[float, float, float] = (0.75, 1.5, 0.02)  # two 1.5 × 3 m wings' panel
    array_tilt_deg: float = 25.0
    window_radius: float = 0.15
    hatch_radius: float = 0.5


def habitat(variant: str = "default", dims: HabitatDimensions | None = None) -> list[MeshPart]:
    """A habitat module on legs, its side hatch facing +x: white hull with radiator panels,
    foil (MLI) patches, windows, a hatch, four legs and a solar array on a mast."""
    d = dims or HabitatDimensions()
    axis_z = d.clearance + d.radius
    along_y = m.rotation_x(-90.0)  # the lathe's +z becomes +y
    half = d.length / 2 - d.dome
    steps = 5
    # One profile: dome, cylinder, dome (tangent-continuous, so no crease at the joins).
    bottom = [
        (d.radius * np.cos(a), -half - d.dome * np.sin(a))
        for a in np.radians(np.linspace(90.0, 0.0, steps + 1))
    ]
    top = [
        (d.radius * np.cos(a), half + d.dome * np.sin(a))
        for a in np.radians(np.linspace(0.0, 90.0, steps + 1))
    ]
    hull = m.lathe(bottom + top, segments=24)
    centre = (0.0, 0.0, axis_z)
    parts = [_part(hull.transformed(along_y, centre), "white_paint")]

    def shell_patch(radius: float, y0: float, y1: float, from_deg: float, to_deg: float) -> Mesh:
        """A curved patch on the hull; azimuth 0° is +x, 90° is up (+z)."""
        sweep = to_deg - from_deg
        # After the turn to lie along y, the lathe's azimuth φ points along (cos φ, 0, −sin φ):
        # our angle θ (towards +z) is φ = −θ.
        strip = m.lathe([(radius, y0), (radius, y1)], max(2, int(sweep / 10)), sweep, -to_deg)
        return strip.transformed(along_y, centre)

    # Body-mounted radiators (white silicate paint) on both flanks, above the windows.
    for from_deg in (25.0, 120.0):
        parts.append(
            _part(
                shell_patch(d.radius + 0.03, -1.9, 1.9, from_deg, from_deg + 40),
                "radiator_white",
                False,
            )
        )
    # MLI foil patches at both ends of the cylinder and on the underside.
    for y0, y1 in ((-half, -half + 0.8), (half - 0.8, half)):
        parts.append(_part(shell_patch(d.radius + 0.02, y0, y1, 190.0, 350.0), "mli_kapton", False))
    # Windows on the +x side, either side of the hatch.
    for y in (-1.6, 1.6):
        window = m.cylinder(d.window_radius, 0.08, segments=12)
        turn = m.rotation_y(90.0)
        x = float(np.sqrt(d.radius**2 - 0.35**2))  # on the hull's surface
        parts.append(_part(window.transformed(turn, (x, y, axis_z + 0.35)), "window", False))
    # Side hatch facing +x: a frame ring (aluminium) and its door.
    hatch = m.cylinder(d.hatch_radius, 0.14, segments=20).transformed(
        m.rotation_y(90.0), (d.radius - 0.02, 0.0, axis_z - 0.15)
    )
    parts.append(_part(hatch, "aluminium"))
    door = m.cylinder(d.hatch_radius * 0.8, 0.04, segments=20).transformed(
        m.rotation_y(90.0), (d.radius + 0.06, 0.0, axis_z - 0.15)
    )
    parts.append(_part(door, "white_paint", False))
    # Four splayed legs from the hull's underside to footpads.
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            top_point = (sx * 0.8, sy * (half - 0.3), axis_z - d.radius * 0.85)
            foot = (sx * 1.45, sy * (half + 0.2), d.pad_radius * 0.2)
            parts.append(_part(m.tube([top_point, foot], d.leg_radius, 10), "aluminium"))
            pad = m.cylinder(d.pad_radius, 0.05, segments=12).transformed(
                translation=(foot[0], foot[1], 0.025)
            )
            parts.append(_part(pad, "aluminium"))
    # Solar array on a mast above the hull, tilted towards +x.
    mast_top = axis_z + d.radius + 0.9
    parts.append(
        _part(
            m.cylinder(0.05, 1.0, 10).transformed(translation=(0, 0, mast_top - 0.5)), "aluminium"
        )
    )
    tilt = m.rotation_y(-d.array_tilt_deg)
    for sy in (1.0, -1.0):
        wing = m.box(d.array_half).transformed(
            tilt, (0.0, sy * (d.array_half[1] + 0.05), mast_top + 0.05)
        )
        parts.append(_part(wing, "solar_cell"))
    parts.append(
        _part(
            m.box((0.05, 0.05, 0.05)).transformed(translation=(0, 0, mast_top + 0.02)), "aluminium"
        )
    )
    return _ground(parts)


# --- ladders --------------------------------------------------------------------------------
@dataclass(frozen=True)
class LadderDimensions:
    """Aluminium ladders, metres. Sources: docs/objects.md, "Ladders" (ANSI A14.2 sizes).

    Attributes:
        height: standing height of the top step / rail tops.
        base_width: outside width between the front rails at the ground.
        top_width: the same at the top (step ladders flare ≥ 1.25 in per ft).
        rail: half sizes (across, deep) of a rectangular 3 × 1 in rail section.
        step_pitch: vertical distance between steps / rungs (12 in).
        step_depth: step depth front to back (3 in minimum; 3.5 in here).
        lean_deg: each frame's angle from vertical (A-frame), or the climbing side's
            (tripod: 4-to-1 rule, atan(1/4) = 14°).
    """

    height: float = 1.83  # 6 ft
    base_width: float = 0.56
    top_width: float = 0.36
    rail: tuple[float, float] = (0.0127, 0.038)
    step_pitch: float = 0.305
    step_depth: float = 0.089
    lean_deg: float = 14.0


#: Ladder types: two ANSI type-I step ladders and a three-legged (orchard) straight ladder
#: leaning on its rear pole.
LADDER_TYPES: dict[str, LadderDimensions] = {
    "a_frame_6ft": LadderDimensions(),
    "a_frame_4ft": LadderDimensions(height=1.22, base_width=0.5, top_width=0.36),
    "tripod_8ft": LadderDimensions(height=2.3, base_width=0.75, top_width=0.2, lean_deg=14.0),
}


def _rail(start, end, half_across: float, half_deep: float, across_axis) -> Mesh:
    """A rectangular rail from ``start`` to ``end``; its wide side faces ``across_axis``."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    length = float(np.linalg.norm(end - start))
    along = (end - start) / length
    across = np.asarray(across_axis, float)
    across = across - np.dot(across, along) * along
    across /= np.linalg.norm(across)
    deep = np.cross(along, across)
    frame = np.stack([across, deep, along], axis=1)  # box x → across, y → deep, z → along
    return m.box((half_across, half_deep, length / 2)).transformed(frame, (start + end) / 2)


def ladder(variant: str = "a_frame_6ft") -> list[MeshPart]:
    """An aluminium ladder, its climbing side facing +x: a step ladder (A-frame) or a straight
    ladder leaning on a rear pole (tripod), from :data:`LADDER_TYPES`."""
    d = LADDER_TYPES[variant]
    run = d.height * np.tan(np.radians(d.lean_deg))  # how far each frame leans
    parts: list[MeshPart] = []
    for sy in (1.0, -1.0):  # the two climbing-side rails, tapering towards the top
        foot = (run / 2 if variant.startswith("a_frame") else run * 0.75, sy * d.base_width / 2, 0)
        top = (foot[0] - run, sy * d.top_width / 2, d.height)
        parts.append(_part(_rail(foot, top, *d.rail, (0, 1, 0)), "aluminium"))
    front_foot_x = run / 2 if variant.startswith("a_frame") else run * 0.75
    top_x = front_foot_x - run
    if variant.startswith("a_frame"):
        for sy in (1.0, -1.0):  # rear frame: round tubes, mirrored about the top
            foot = (top_x - run, sy * d.base_width / 2, 0.0)
            top = (top_x, sy * d.top_width / 2, d.height)
            parts.append(_part(m.tube([foot, top], 0.016, 8), "aluminium"))
        for zk in (0.25, 0.55):  # rear braces between the rear tubes
            z = zk * d.height
            x = top_x - run * (1 - z / d.height)
            w = d.base_width / 2 + (d.top_width - d.base_width) / 2 * z / d.height
            parts.append(_part(m.tube([(x, -w, z), (x, w, z)], 0.01, 6), "aluminium"))
        top_cap = m.rounded_box((0.12, d.top_width / 2 + 0.03, 0.025), 0.02)
        parts.append(
            _part(top_cap.transformed(translation=(top_x - 0.02, 0, d.height)), "aluminium")
        )
    else:  # tripod: one rear pole from the top to a foot behind
        pole_foot = (top_x - 1.3 * run, 0.0, 0.0)
        parts.append(_part(m.tube([pole_foot, (top_x, 0.0, d.height)], 0.02, 8), "aluminium"))
    # Steps (A-frame: flat 3.5 in steps) or round rungs (tripod), 12 in apart.
    count = int(np.floor((d.height - 0.1) / d.step_pitch))
    for k in range(1, count + 1):
        z = k * d.step_pitch
        if z > d.height - 0.08:
            break
        x = front_foot_x - run * z / d.height
        w = d.base_width / 2 + (d.top_width - d.base_width) / 2 * z / d.height - d.rail[0]
        if variant.startswith("a_frame"):
            step = m.box((d.step_depth / 2, w, 0.012)).transformed(
                translation=(x - d.step_depth / 2, 0, z)
            )
        else:
            step = m.tube([(x, -w, z), (x, w, z)], 0.016, 8, caps=False)
        parts.append(_part(step, "aluminium"))
    return _ground(parts)


# --- novel kinds (held out) -----------------------------------------------------------------
@dataclass(frozen=True)
class LanderDimensions:
    """A small robotic lander (Astrobotic Peregrine class: about 1.9 m tall, 2.5 m wide).

    Sources: docs/objects.md, "Novel kinds".
    """

    deck_half: tuple[float, float, float] = (0.75, 0.75, 0.35)  # the MLI-wrapped body
    deck_bottom: float = 0.9
    tank_radius: float = 0.32
    leg_span: float = 1.45  # footpad centres from the centre: 2.4 m across the pads
    leg_radius: float = 0.04
    pad_radius: float = 0.18
    panel_half: tuple[float, float, float] = (0.02, 0.6, 0.35)  # side-mounted solar panel


def lander(variant: str = "default", dims: LanderDimensions | None = None) -> list[MeshPart]:
    """A four-legged lander: foil-wrapped body, propellant tanks, an engine bell, footpads,
    a side solar panel and a payload deck."""
    d = dims or LanderDimensions()
    z_body = d.deck_bottom + d.deck_half[2]
    parts = [
        _part(
            m.rounded_box(d.deck_half, 0.04).transformed(translation=(0, 0, z_body)), "mli_kapton"
        )
    ]
    top = d.deck_bottom + 2 * d.deck_half[2]
    deck = m.box((d.deck_half[0] + 0.05, d.deck_half[1] + 0.05, 0.02))
    parts.append(_part(deck.transformed(translation=(0, 0, top + 0.02)), "aluminium"))
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):  # tanks poking out below the body
        tank = m.ellipsoid((d.tank_radius,) * 3, segments=14)
        centre = (sx * 0.45, sy * 0.45, d.deck_bottom - 0.05)
        parts.append(_part(tank.transformed(translation=centre), "aluminium"))
    bell = m.lathe([(0.12, 0.0), (0.22, -0.3)][::-1], segments=16)  # open nozzle, exit at bottom
    parts.append(_part(bell.transformed(translation=(0, 0, d.deck_bottom - 0.05)), "aluminium"))
    for angle in (45.0, 135.0, 225.0, 315.0):
        c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
        hip = (0.7 * c, 0.7 * s, d.deck_bottom + 0.2)
        foot = (d.leg_span * c, d.leg_span * s, 0.06)
        parts.append(_part(m.tube([hip, foot], d.leg_radius, 8), "aluminium"))
        strut = ((0.55 * c, 0.55 * s, d.deck_bottom), foot)
        parts.append(_part(m.tube(list(strut), d.leg_radius * 0.6, 6), "aluminium"))
        pad = m.lathe(
            [(0.0, 0.0), (d.pad_radius, 0.0), (d.pad_radius * 0.6, 0.07), (0.0, 0.07)], 12
        )
        parts.append(_part(pad.transformed(translation=(foot[0], foot[1], 0.0)), "aluminium"))
    panel = m.box(d.panel_half).transformed(translation=(d.deck_half[0] + 0.04, 0, z_body))
    parts.append(_part(panel, "solar_cell"))
    antenna = m.lathe([(0.0, 0.0), (0.2, 0.08), (0.21, 0.09)], 14)  # a dish on the deck
    parts.append(_part(antenna.transformed(translation=(-0.35, 0.3, top + 0.2)), "white_paint"))
    parts.append(
        _part(
            m.cylinder(0.02, 0.2, 6).transformed(translation=(-0.35, 0.3, top + 0.12)), "aluminium"
        )
    )
    return _ground(parts)


@dataclass(frozen=True)
class RoverDimensions:
    """A polar prospecting rover (NASA VIPER class: about 1.5 × 1.5 × 2.5 m, mast 2.4 m).

    Sources: docs/objects.md, "Novel kinds".
    """

    body_half: tuple[float, float, float] = (0.65, 0.5, 0.25)
    body_bottom: float = 0.45
    wheel_radius: float = 0.25
    wheel_half_width: float = 0.1
    track_half: float = 0.65  # wheel centres from the centre line
    wheelbase_half: float = 0.55
    mast_height: float = 2.4
    panel_half: tuple[float, float, float] = (0.015, 0.45, 0.3)  # vertical side solar panels


def rover(variant: str = "default", dims: RoverDimensions | None = None) -> list[MeshPart]:
    """A four-wheeled rover facing +x: white chassis, vertical solar panels on the flanks
    and the back, aluminium wheels, a mast with a camera head."""
    d = dims or RoverDimensions()
    z_body = d.body_bottom + d.body_half[2]
    body = m.rounded_box(d.body_half, 0.05).transformed(translation=(0, 0, z_body))
    parts = [_part(body, "radiator_white")]
    for sx in (1.0, -1.0):
        for sy in (1.0, -1.0):
            wheel = m.cylinder(d.wheel_radius, 2 * d.wheel_half_width, 18).transformed(
                m.rotation_x(90.0), (sx * d.wheelbase_half, sy * d.track_half, d.wheel_radius)
            )
            parts.append(_part(wheel, "aluminium"))
            arm = [
                (sx * d.wheelbase_half, sy * d.track_half, d.wheel_radius),
                (sx * 0.3, sy * d.body_half[1], z_body - 0.1),
            ]
            parts.append(_part(m.tube(arm, 0.035, 8), "aluminium"))
    for sy in (1.0, -1.0):  # panels on the flanks, standing above the wheels
        panel = m.box(d.panel_half).transformed(
            m.rotation_z(90.0), (0.0, sy * (d.body_half[1] + 0.02), z_body + d.body_half[2] + 0.25)
        )
        parts.append(_part(panel, "solar_cell"))
    back = m.box(d.panel_half).transformed(translation=(-d.body_half[0] - 0.02, 0, z_body + 0.3))
    parts.append(_part(back, "solar_cell"))
    mast_base = (0.45, 0.0, z_body + d.body_half[2])
    mast_top = (0.45, 0.0, d.mast_height - 0.12)
    parts.append(_part(m.tube([mast_base, mast_top], 0.04, 10), "aluminium"))
    head = m.rounded_box((0.08, 0.2, 0.07), 0.03).transformed(
        translation=(0.47, 0, d.mast_height - 0.07)
    )
    parts.append(_part(head, "white_paint"))
    return _ground(parts)


# --- the registry of kinds ------------------------------------------------------------------
@dataclass(frozen=True)
class ObjectKind:
    """A registered object kind.

    Attributes:
        name: its name in scenarios and configs.
        build: ``build(variant) -> parts`` in the object frame.
        variants: the variant names; a placement without one picks by hash.
        novel: held out (the 'novel' test set only).
    """

    name: str
    build: Callable[[str], list[AnyPart]]
    variants: tuple[str, ...] = ("default",)
    novel: bool = False


#: Object kinds by name (the built-ins, then whatever :func:`register_object` adds).
OBJECT_KINDS: dict[str, ObjectKind] = {
    "astronaut": ObjectKind("astronaut", astronaut, tuple(ASTRONAUT_POSES)),
    "habitat": ObjectKind("habitat", habitat),
    "ladder": ObjectKind("ladder", ladder, tuple(LADDER_TYPES)),
    "lander": ObjectKind("lander", lander, novel=True),
    "rover": ObjectKind("rover", rover, novel=True),
}
#: The kinds that make the OOD test data and the scenarios.
MAIN_KINDS: tuple[str, ...] = ("astronaut", "habitat", "ladder")
#: Held-out kinds: never used to build, fit, tune or calibrate anything.
NOVEL_KINDS: tuple[str, ...] = ("lander", "rover")


def register_object(
    kind: str,
    parts: Callable[..., list[AnyPart]],
    variants: Sequence[str] | None = None,
    novel: bool = False,
) -> None:
    """Add an object kind by name (usable in scenarios and in OOD data that lists it).

    Args:
        kind: its name.
        parts: ``parts()`` returning its parts, or ``parts(variant)`` when ``variants`` is
            given.
        variants: the names ``parts`` accepts; placements pick one by hash.
        novel: mark it held out (:func:`novel_kinds` lists it; the default OOD data refuses
            it, :meth:`~parce_bench.sim.dataset.DatasetGenerator.novel_images` renders it).
    """
    build = parts if variants else (lambda _variant: parts())
    OBJECT_KINDS[kind] = ObjectKind(kind, build, tuple(variants or ("default",)), novel)
    _cached_model.cache_clear()


def is_novel(kind: str) -> bool:
    """Whether ``kind`` is held out (a built-in of :data:`NOVEL_KINDS` or registered novel)."""
    return _kind(kind).novel


def novel_kinds() -> tuple[str, ...]:
    """Every held-out kind: :data:`NOVEL_KINDS` and those registered with ``novel=True``."""
    return tuple(name for name, spec in OBJECT_KINDS.items() if spec.novel)


def _kind(kind: str) -> ObjectKind:
    if kind not in OBJECT_KINDS:
        raise ValueError(unknown_name_message("object kind", kind, sorted(OBJECT_KINDS)))
    return OBJECT_KINDS[kind]


def placement_variant(kind: str, x: float, y: float, yaw_deg: float, scale: float = 1.0) -> str:
    """The variant a placement without an explicit one gets: a hash of the placement.

    Rounded to millimetres and millidegrees, so the same numbers from YAML or arithmetic
    give the same variant on every run and machine (CRC-32, not Python's salted ``hash``).
    """
    variants = _kind(kind).variants
    key = (
        f"{kind}|{round(x, 3):.3f}|{round(y, 3):.3f}|{round(yaw_deg, 3):.3f}|{round(scale, 3):.3f}"
    )
    return variants[zlib.crc32(key.encode()) % len(variants)]


def object_parts(kind: str, variant: str | None = None) -> list[AnyPart]:
    """The parts of a registered kind (its first variant unless one is named)."""
    spec = _kind(kind)
    variant = spec.variants[0] if variant is None else variant
    if variant not in spec.variants:
        raise ValueError(unknown_name_message(f"{kind} variant", variant, list(spec.variants)))
    return spec.build(variant)


@dataclass(frozen=True)
class ObjectLink:
    """One link of an object's body: a visual mesh, and its convex hull when it collides."""

    material: Material
    mesh: Mesh
    collide: bool


@dataclass(frozen=True)
class ObjectModel:
    """What :func:`spawn_object` needs, in the object frame at scale 1.

    Every colliding part is a link of its own whose collision shape is the convex hull of
    its mesh; the non-colliding parts (surface details) are merged per material into
    visual-only links. A link never has a collision shape without a visual one: TinyRenderer
    draws a link's collision shape, in white, when the link has no visual shape (seen: a
    collision-only sphere covered 563 px).

    Attributes:
        links: the body's links.
        low, high: the object's axis-aligned bounds.
    """

    links: list[ObjectLink]
    low: np.ndarray = field(default_factory=lambda: np.zeros(3))
    high: np.ndarray = field(default_factory=lambda: np.zeros(3))

    @property
    def visuals(self) -> list[tuple[Material, Mesh]]:
        """``[(material, mesh), ...]`` of every link."""
        return [(link.material, link.mesh) for link in self.links]

    @property
    def triangle_count(self) -> int:
        return sum(link.mesh.triangle_count for link in self.links)


@lru_cache(maxsize=64)
def _cached_model(kind: str, variant: str) -> ObjectModel:
    parts = object_parts(kind, variant)
    meshes = [part.to_mesh() for part in parts]
    links = [
        ObjectLink(part.material, mesh, True)
        for part, mesh in zip(parts, meshes, strict=True)
        if part.collide
    ]
    details: dict[Material, list[Mesh]] = {}
    for part, mesh in zip(parts, meshes, strict=True):
        if not part.collide:
            details.setdefault(part.material, []).append(mesh)
    links += [ObjectLink(material, m.merge(group), False) for material, group in details.items()]
    everything = np.concatenate([mesh.vertices for mesh in meshes])
    return ObjectModel(links, everything.min(axis=0), everything.max(axis=0))


def object_model(kind: str, variant: str | None = None) -> ObjectModel:
    """The (cached) meshes of a kind's variant, in its frame at scale 1."""
    spec = _kind(kind)
    return _cached_model(kind, spec.variants[0] if variant is None else variant)


def footprint(
    kind: str,
    x: float,
    y: float,
    yaw_deg: float,
    scale: float = 1.0,
    variant: str | None = None,
) -> np.ndarray:
    """Corners (4, 2) of the object's ground footprint rectangle in the world.

    The rectangle bounds every vertex (an overhanging solar array included), so a planner
    that keeps out of it never touches the object. The variant is the placement's
    (:func:`placement_variant`) unless given, exactly as :func:`spawn_object` builds it.
    """
    variant = variant or placement_variant(kind, x, y, yaw_deg, scale)
    model = object_model(kind, variant)
    low, high = model.low[:2] * scale, model.high[:2] * scale
    rect = np.array([[low[0], low[1]], [high[0], low[1]], [high[0], high[1]], [low[0], high[1]]])
    yaw = np.radians(yaw_deg)
    rotation = np.array([[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]])
    return rect @ rotation.T + np.array([x, y])


def _shapes(client: p, kind: str, variant: str, scale: float) -> tuple[list[int], list[int]]:
    """Visual and collision shape ids (−1: none) of one body's links."""
    from pybullet_utils.bullet_client import BulletClient

    cache = None
    if isinstance(client, BulletClient):  # the global module may reconnect: no cache
        cache = client.__dict__.setdefault("_parce_bench_shapes", {})
        key = (kind, variant, float(scale), id(OBJECT_KINDS[kind]))
        if key in cache:
            return cache[key]
    model = object_model(kind, variant)
    visuals, collisions = [], []
    for link in model.links:
        vertices = link.mesh.vertices * scale
        visuals.append(
            client.createVisualShape(
                p.GEOM_MESH,
                vertices=vertices.tolist(),
                indices=link.mesh.indices.ravel().tolist(),
                normals=link.mesh.normals.tolist(),
                rgbaColor=link.material.rgba,
                specularColor=list(link.material.specular),
            )
        )
        collisions.append(
            client.createCollisionShape(p.GEOM_MESH, vertices=vertices.tolist())
            if link.collide
            else -1
        )
    if cache is not None:
        cache[key] = (visuals, collisions)
    return visuals, collisions


def spawn_object(
    client: p,
    kind: str,
    position: tuple[float, float, float],
    yaw_deg: float,
    scale: float = 1.0,
    variant: str | None = None,
) -> int:
    """Create one static body of ``kind`` standing at ``position`` (its ground point).

    One link per colliding part (its mesh, and its convex hull for collisions) and one
    visual-only link per material of the surface details, all fixed to a shapeless base —
    one body id for every pixel. The variant is the placement's
    (:func:`placement_variant` of ``position[:2]``, yaw and scale) unless given.

    PyBullet never frees a shape (``removeBody`` keeps it; 400 astronauts spawned and removed
    held 1.4 GB), so a ``BulletClient``'s shapes are made once per (kind, variant, scale) and
    reused by every later body; do not ``resetSimulation`` such a client.
    """
    variant = variant or placement_variant(kind, position[0], position[1], yaw_deg, scale)
    visuals, collisions = _shapes(client, kind, variant, scale)
    count = len(visuals)
    return client.createMultiBody(
        baseMass=0,
        baseCollisionShapeIndex=-1,
        baseVisualShapeIndex=-1,
        basePosition=position,
        baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, float(np.radians(yaw_deg))]),
        linkMasses=[0.0] * count,
        linkCollisionShapeIndices=collisions,
        linkVisualShapeIndices=visuals,
        linkPositions=[[0, 0, 0]] * count,
        linkOrientations=[[0, 0, 0, 1]] * count,
        linkInertialFramePositions=[[0, 0, 0]] * count,
        linkInertialFrameOrientations=[[0, 0, 0, 1]] * count,
        linkParentIndices=[0] * count,
        linkJointTypes=[p.JOINT_FIXED] * count,
        linkJointAxis=[[0, 0, 1]] * count,
    )


# --- pictures -------------------------------------------------------------------------------
#: Albedo of the flat ground in :func:`render_objects`: mid-range lunar regolith (mare 0.07
#: to highland 0.2; docs/objects.md).
PICTURE_GROUND_ALBEDO = 0.12


@dataclass
class ObjectView:
    """One rendered object: ``rgb`` ``(H, W, 3)`` uint8 and its exact ``mask`` ``(H, W)``."""

    kind: str
    variant: str
    rgb: np.ndarray
    mask: np.ndarray


def render_objects(
    kinds: Sequence[str] | None = None,
    variants: int | Sequence[str] = 2,
    height: int = DEFAULT_IMAGE_SIZE[0],
    width: int = DEFAULT_IMAGE_SIZE[1],
    yaw_deg: float = 210.0,
    render=None,
    sun_direction: Sequence[float] | None = None,
) -> list[ObjectView]:
    """Render each kind standing alone on flat ground, as the rover's camera sees it.

    Args:
        kinds: kinds to draw (default: :data:`MAIN_KINDS` then :func:`novel_kinds`).
        variants: the first ``n`` variants of each kind, or the variant names to draw (names
            a kind lacks are skipped for it).
        height, width: image size (the camera model's other values are its defaults).
        yaw_deg: the object's heading relative to the camera's line of sight (180 faces the
            camera; 210 shows three quarters).
        render: a :class:`~parce_bench.sim.rendering.RenderConfig` (default: its defaults).
        sun_direction: unit vector towards the sun (default: the terrain's default sun).

    The camera stands far enough for the object's largest size to fill about half the
    image width; the ground is a plane of albedo :data:`PICTURE_GROUND_ALBEDO`.
    """
    from pybullet_utils.bullet_client import BulletClient

    from parce_bench.camera import CameraModel
    from parce_bench.sim.native_output import native_output_silenced
    from parce_bench.sim.rendering import RenderConfig, render_frame
    from parce_bench.sim.terrain import TerrainConfig

    kinds = list(kinds) if kinds is not None else [*MAIN_KINDS, *novel_kinds()]
    render = render or RenderConfig()
    sun = np.asarray(sun_direction if sun_direction is not None else TerrainConfig().sun_direction)
    camera = CameraModel(width=width, height=height)
    with native_output_silenced():
        client = BulletClient(connection_mode=p.DIRECT)
    views = []
    try:
        plane = client.createCollisionShape(p.GEOM_PLANE)
        ground = client.createMultiBody(0, plane)
        grey = [PICTURE_GROUND_ALBEDO] * 3 + [1.0]
        client.changeVisualShape(
            ground, -1, rgbaColor=grey, specularColor=[0, 0, 0], textureUniqueId=-1
        )
        for kind in kinds:
            spec = _kind(kind)
            names = (
                list(spec.variants[:variants])
                if isinstance(variants, int)
                else [v for v in variants if v in spec.variants]
            )
            for variant in names:
                model = object_model(kind, variant)
                # Far enough for the object's width to span half the horizontal field of
                # view and for its top to clear the image's upper edge (10 % margin).
                size = float(np.max(model.high[:2] - model.low[:2]))
                half_fov_x = np.radians(camera.fov_x_deg / 2)
                above = np.radians(camera.fov_y_deg / 2 - camera.pitch_deg)
                rise = float(model.high[2]) - camera.mount_up
                distance = max(
                    2.0,
                    size / np.tan(half_fov_x) + 0.5 * size,
                    1.1 * rise / np.tan(above) + 0.5 * size,
                )
                body = spawn_object(client, kind, (distance, 0.0, 0.0), yaw_deg, variant=variant)
                try:
                    frame = render_frame(client, camera, np.zeros(3), np.eye(3), sun, render)
                finally:
                    client.removeBody(body)
                views.append(ObjectView(kind, variant, frame.rgb, frame.segmentation == body))
    finally:
        client.disconnect()
    return views
