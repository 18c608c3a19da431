"""Building a scenario's MuJoCo model: the scene file (Robovie, lights, cameras) with the walls
and obstacles generated from a `Geometry`, a pool of mocap pedestrian bodies and hands, and the
top-down camera fitted to the hall. `build_model` returns the compiled model; `World` wraps it.

Pedestrians are mocap bodies: the pedestrian model owns their motion (a person is not pushed
aside by a 40 kg robot). They collide with the robot, so contacts are detectable, but not with
walls or each other (the pedestrian model keeps them apart); slide-joint pedestrians cost about
twice the physics time."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np

from handing_sim.core.errors import AssetError, UserError
from handing_sim.core.geometry import Box, Geometry, Opening

POOL_LIMIT = 200  # pedestrian bodies a World can hold; the hall at its busiest held about 30
WALL_THICKNESS = 0.2  # m; walls are built outside the inner floor, which stays exactly L x W
PED_TORSO_RADIUS = 0.20  # m: half the shoulder width of an adult (about 0.4 m)
PED_HEAD_RADIUS = 0.11  # m
PED_DEFAULT_HEIGHT = 1.65  # m, used for a slot until `World.activate_pedestrian` sets its height
PED_HEIGHT_RANGE = (0.5, 2.5)  # m, accepted by `World.activate_pedestrian`
PARK_Z = -5.0  # m: parked pedestrians wait below the floor, out of every camera's view
PARK_X0, PARK_SPACING, PARK_Y = 100.0, 2.0, 100.0  # m: apart, so their bounding boxes never meet

# Collision bits, as documented in assets/robovie.xml.
STATIC_CONTYPE, STATIC_CONAFFINITY = 1, 0
PED_CONTYPE, PED_CONAFFINITY = 8, 2 | 4
# A mocap body has infinite mass: with MuJoCo's default stiff contact a pedestrian who walks
# into the robot shoves the 40 kg robot 1.3 m and tilts it 33 degrees (measured). People are
# soft and give way on contact, so their geoms make a weak, slow contact (solimp 0.05-0.3,
# solref 0.2 s) whose parameters win the mix (solmix): the same walk-through is a bump of
# 0.2 m with the robot upright. The contact is still detected (robot_pedestrian_contacts).
PED_SOLREF = (0.2, 1.0)
PED_SOLIMP = (0.05, 0.3, 0.05, 0.5, 2.0)
PED_SOLMIX = 1e6

# The corridor of the human-giver observations (paper section III): 5 m wide, open at both ends.
CORRIDOR_GEOMETRY = Geometry(
    length=20.0,
    width=5.0,
    openings=(Opening("station", "west", 0.0, 5.0), Opening("event_hall", "east", 0.0, 5.0)),
)


def one_line(exc: BaseException) -> str:
    """An exception's message on one line (MuJoCo's span several)."""
    return " ".join(str(exc).split())


def build_model(geometry: Geometry, n_pedestrians: int, scene_path: Path) -> mujoco.MjModel:
    """The compiled model of `scene_path` with `geometry`'s walls and obstacles and a pool of
    `n_pedestrians` parked pedestrian bodies. Raises AssetError for a scene that cannot be
    loaded or compiled and UserError for a pool larger than POOL_LIMIT."""
    if not 0 <= int(n_pedestrians) <= POOL_LIMIT:
        raise UserError(f"{n_pedestrians} pedestrians requested; the pool holds 0 to {POOL_LIMIT}")
    spec = _load_spec(scene_path)
    _add_walls(spec, geometry)
    _add_pedestrians(spec, int(n_pedestrians))
    _add_flyer_site_sensor(spec)
    _fit_top_down_camera(spec, geometry)
    try:
        return spec.compile()
    except Exception as exc:  # MuJoCo raises ValueError with a multi-line message
        raise AssetError(f"{scene_path}: does not compile: {one_line(exc)}") from None


def build_robot_alone(
    geometry: Geometry, scene_path: Path, statics: frozenset[str]
) -> mujoco.MjModel:
    """The scene's robot alone, for the physics steps in which nothing but the floor and the
    static geoms named in `statics` (walls, obstacles) can touch it (World.advance_alone):
    `build_lean` without pedestrians."""
    return _compiled(_lean_spec(geometry, scene_path, statics), scene_path, "the robot alone")


def build_lean(
    geometry: Geometry, n_pedestrians: int, scene_path: Path, statics: frozenset[str]
) -> mujoco.MjModel:
    """`build_model`'s scene for stepping while nothing but the floor and the static geoms
    named in `statics` (walls, obstacles) can touch the robot (World.advance_scripted): the
    same pedestrian pool and the flyer site's sensor; left out are every other static geom,
    and all that feeds nothing back into the physics: the robot's geoms that collide with
    nothing (they have no mass: the `visual` class's density is 0), the scene's own sensors,
    cameras and lights. A static geom the robot cannot reach makes no contact, so its steps
    are the full model's, bit for bit (tests/test_step_memo.py, tests/test_scripted_steps.py);
    a box it cannot reach still costs a narrow-phase test per robot geom at every step, since
    a wall's bounding sphere spans half the hall. The bodies, joints, actuators and mocap
    bodies are the full model's, in the same order."""
    spec = _lean_spec(geometry, scene_path, statics)
    _add_pedestrians(spec, int(n_pedestrians))
    _add_flyer_site_sensor(spec)
    return _compiled(spec, scene_path, "the lean scene")


def _lean_spec(geometry: Geometry, scene_path: Path, statics: frozenset[str]) -> mujoco.MjSpec:
    spec = _load_spec(scene_path)
    _add_walls(spec, geometry)
    for geom in list(spec.worldbody.geoms):
        if geom.type != mujoco.mjtGeom.mjGEOM_PLANE and geom.name not in statics:
            spec.delete(geom)
    for body in spec.bodies:
        if body.mocap:  # the flyer: its mass is its own (a mocap body's moves nothing)
            continue
        for geom in list(body.geoms):
            if geom.contype == 0 and geom.conaffinity == 0:
                spec.delete(geom)
    for element in [*spec.sensors, *spec.cameras, *spec.lights]:
        spec.delete(element)
    return spec


def _compiled(spec: mujoco.MjSpec, scene_path: Path, what: str) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as exc:
        raise AssetError(f"{scene_path}: {what} does not compile: {one_line(exc)}") from None


FLYER_SITE_SENSOR = "r_clip_pos"


def _add_flyer_site_sensor(spec: mujoco.MjSpec) -> None:
    """The clip's flyer site position at every physics step, where the handover rule measures:
    World.advance_scripted reads it after steps run without Python between them. A position
    sensor reads the site's position as the step's kinematics leave it and feeds nothing back
    into the physics."""
    spec.add_sensor(
        name=FLYER_SITE_SENSOR,
        type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        objname="r_clip",
    )


def park(k: int) -> list[float]:
    """Where pedestrian slot `k` waits while nobody uses it (m)."""
    return [PARK_X0 + PARK_SPACING * k, PARK_Y, PARK_Z]


def ped_shapes(height: float) -> tuple[tuple[float, float], float]:
    """((torso capsule centre z, half-length), head centre z) for a person `height` m tall."""
    neck = height - 2.0 * PED_HEAD_RADIUS
    half = max(neck / 2 - PED_TORSO_RADIUS, 0.01)
    return (neck / 2, half), height - PED_HEAD_RADIUS


def _load_spec(path: Path) -> mujoco.MjSpec:
    try:
        return mujoco.MjSpec.from_file(str(path))
    except Exception as exc:
        raise AssetError(f"{path}: cannot be loaded: {one_line(exc)}") from None


def _static_box(
    spec: mujoco.MjSpec, name: str, center: tuple[float, float, float], half: tuple, mat: str
) -> None:
    geom = spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        pos=list(center),
        size=list(half),
        contype=STATIC_CONTYPE,
        conaffinity=STATIC_CONAFFINITY,
    )
    if spec.material(mat) is not None:
        geom.material = mat


def _add_walls(spec: mujoco.MjSpec, geometry: Geometry) -> None:
    hl, hw, h = geometry.length / 2, geometry.width / 2, geometry.wall_height
    t = WALL_THICKNESS
    outward = {
        "south": (0.0, -1.0),
        "north": (0.0, 1.0),
        "west": (-1.0, 0.0),
        "east": (1.0, 0.0),
    }
    for i, (a, b) in enumerate(geometry.wall_segments()):
        mid = 0.5 * (a + b)
        horizontal = abs(a[1] - b[1]) < 1e-9
        if horizontal:
            side = "north" if mid[1] > 0 else "south"
        else:
            side = "east" if mid[0] > 0 else "west"
        n = np.array(outward[side])
        c = mid + n * t / 2
        span = float(np.linalg.norm(b - a))
        # Extend each segment by the thickness at the hall's corners so the corners close.
        corner = [abs(abs(p[0]) - hl) < 1e-9 and abs(abs(p[1]) - hw) < 1e-9 for p in (a, b)]
        extra = t * sum(corner)
        shift = np.zeros(2)
        d = (b - a) / span
        if corner[0]:
            shift -= d * t / 2
        if corner[1]:
            shift += d * t / 2
        c = c + shift
        half_len = (span + extra) / 2
        half = (half_len, t / 2, h / 2) if horizontal else (t / 2, half_len, h / 2)
        _static_box(spec, f"wall{i}_{side}", (c[0], c[1], h / 2), half, "wall")
    for j, box in enumerate(geometry.obstacles):
        _add_obstacle(spec, j, box)


def _add_obstacle(spec: mujoco.MjSpec, j: int, box: Box) -> None:
    center = (box.center[0], box.center[1], box.height / 2)
    half = (box.half_size[0], box.half_size[1], box.height / 2)
    _static_box(spec, f"obstacle{j}_{box.name}", center, half, "obstacle")


def _add_pedestrians(spec: mujoco.MjSpec, n: int) -> None:
    has_mat = spec.material("pedestrian") is not None
    common = {
        "contype": PED_CONTYPE,
        "conaffinity": PED_CONAFFINITY,
        "group": 1,
        "solref": list(PED_SOLREF),
        "solimp": list(PED_SOLIMP),
        "solmix": PED_SOLMIX,
    }
    torso, head = ped_shapes(PED_DEFAULT_HEIGHT)
    # All bodies first, then all hands: their mocap indices are then two contiguous ranges.
    for k in range(n):
        body = spec.worldbody.add_body(name=f"ped{k}", mocap=True, pos=park(k))
        g = body.add_geom(
            name=f"ped{k}_torso",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[PED_TORSO_RADIUS, torso[1], 0.0],
            pos=[0.0, 0.0, torso[0]],
            **common,
        )
        h = body.add_geom(
            name=f"ped{k}_head",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[PED_HEAD_RADIUS, 0.0, 0.0],
            pos=[0.0, 0.0, head],
            **common,
        )
        if has_mat:
            g.material = "pedestrian"
            h.material = "skin"
    for k in range(n):
        # The hand is its own mocap body so the pedestrian model can reach it out; it is seen
        # (group 1) but never collides: a hand meeting the flyer is a handover, not a contact
        # (handing_sim.sim.handover).
        hand = spec.worldbody.add_body(name=f"ped{k}_hand_body", mocap=True, pos=park(k))
        hg = hand.add_geom(
            name=f"ped{k}_hand_geom",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.04, 0.0, 0.0],
            contype=0,
            conaffinity=0,
            group=1,
        )
        if has_mat:
            hg.material = "skin"
        hand.add_site(name=f"ped{k}_hand", size=[0.01, 0.0, 0.0], group=5)


def _fit_top_down_camera(spec: mujoco.MjSpec, geometry: Geometry) -> None:
    cam = spec.camera("top_down")
    if cam is None:
        return
    # Fit the inner floor plus 1 m of margin into a 4:3 image: the vertical field of view spans
    # y, the horizontal spans x.
    half_fov = math.radians(cam.fovy) / 2
    margin = 1.0
    z_y = (geometry.width / 2 + margin) / math.tan(half_fov)
    z_x = (geometry.length / 2 + margin) / (math.tan(half_fov) * 4.0 / 3.0)
    cam.pos = [0.0, 0.0, max(z_y, z_x, 3.0)]
