"""The world builder and its named accessors: hall size, robot size, pedestrians, contacts,
gaze, flyer, errors and rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _render import needs_backend

from handing_sim.core.errors import PhysicsError, UserError
from handing_sim.core.geometry import Geometry
from handing_sim.robot.command import RobotCommand
from handing_sim.sim.stepper import Stepper
from handing_sim.sim.world import World


@pytest.fixture(scope="module")
def world() -> World:
    return World(n_pedestrians=4)


@pytest.fixture(autouse=True)
def _fresh(world: World) -> None:
    world.reset()


def _wall_faces(world: World) -> dict[str, float]:
    """Inner face coordinate of each wall side, from the compiled wall geoms."""
    m = world.model
    faces: dict[str, list[float]] = {"south": [], "north": [], "west": [], "east": []}
    for g in range(m.ngeom):
        name = m.geom(g).name
        if not name.startswith("wall"):
            continue
        side = name.split("_")[-1]
        pos, size = m.geom_pos[g], m.geom_size[g]
        axis = 1 if side in ("south", "north") else 0
        sign = 1.0 if side in ("north", "east") else -1.0
        faces[side].append(pos[axis] - sign * size[axis])
    return {side: float(np.mean(v)) for side, v in faces.items()}


def test_inner_floor_is_8_by_12_with_walls_2_5_m_high(world: World) -> None:
    f = _wall_faces(world)
    assert f["east"] - f["west"] == pytest.approx(12.0, abs=1e-9)
    assert f["north"] - f["south"] == pytest.approx(8.0, abs=1e-9)
    m = world.model
    walls = [g for g in range(m.ngeom) if m.geom(g).name.startswith("wall")]
    assert all(2 * m.geom_size[g, 2] == pytest.approx(2.5) for g in walls)


def test_openings_are_gaps_in_the_walls(world: World) -> None:
    """A point in each opening's gap lies in no wall box; a point on a wall lies in one."""
    m, geometry = world.model, world.geometry
    walls = [g for g in range(m.ngeom) if m.geom(g).name.startswith("wall")]

    def in_wall(p: np.ndarray) -> bool:
        return any(np.all(np.abs(p - m.geom_pos[g, :2]) <= m.geom_size[g, :2]) for g in walls)

    outward = {"west": (-0.1, 0), "east": (0.1, 0), "south": (0, -0.1), "north": (0, 0.1)}
    for op in geometry.openings:
        p = geometry.opening_point(op) + np.array(outward[op.wall])
        assert not in_wall(p), op.name
    assert in_wall(np.array([0.0, -4.1]))  # the south wall has no opening


def test_robot_size_comes_from_its_geometry(world: World) -> None:
    assert world.robot_height == pytest.approx(1.2, abs=0.005)
    assert world.robot_radius == pytest.approx(0.3)


def test_reset_places_the_robot(world: World) -> None:
    world.reset(robot_pose=(1.5, -2.0, 2.5))
    world.step(20)
    np.testing.assert_allclose(world.robot_pose(), [1.5, -2.0, 2.5], atol=2e-3)
    assert world.time == pytest.approx(20 * world.dt)
    assert world.flyer_holder() is None


def test_pedestrian_pose_and_height(world: World) -> None:
    world.activate_pedestrian(2, 1.80)
    world.set_pedestrians(
        np.array([2]), np.array([[3.0, 1.0]]), np.array([-2.0]), np.array([[2.7, 1.1, 1.0]])
    )
    world.step()
    np.testing.assert_allclose(world.pedestrian_pose(2), [3.0, 1.0, -2.0], atol=1e-9)
    np.testing.assert_allclose(world.ped_hand_position(2), [2.7, 1.1, 1.0])
    m, d = world.model, world.data
    head = m.geom("ped2_head").id
    torso = m.geom("ped2_torso").id
    assert d.geom_xpos[head, 2] + m.geom_size[head, 0] == pytest.approx(1.80)
    # The torso capsule stands on the floor.
    bottom = d.geom_xpos[torso, 2] - m.geom_size[torso, 1] - m.geom_size[torso, 0]
    assert bottom == pytest.approx(0.0, abs=1e-9)
    assert m.geom_rbound[torso] == pytest.approx(m.geom_size[torso, 1] + m.geom_size[torso, 0])
    world.deactivate_pedestrian(2)
    assert world.pedestrian_pose(2)[0] > 50 and not world.pedestrian_active(2)


def test_pedestrians_collide_with_the_robot_but_not_each_other(world: World) -> None:
    for k in range(3):
        world.activate_pedestrian(k, 1.7)
    # Slot 0 overlaps the robot's chassis, slots 1 and 2 overlap each other far from it.
    xy = np.array([[0.45, 0.0], [3.0, 2.0], [3.2, 2.0]])
    world.set_pedestrians(np.arange(3), xy, np.zeros(3), np.column_stack([xy, np.ones(3)]))
    world.step()
    assert world.robot_pedestrian_contacts() == [0]
    m, d = world.model, world.data
    ped_geoms = {m.geom(f"ped{k}_{p}").id for k in (1, 2) for p in ("torso", "head")}
    pairs = [set(d.contact.geom[i]) for i in range(d.ncon)]
    assert not any(p <= ped_geoms for p in pairs)


def test_a_pedestrian_at_a_wall_makes_no_contact(world: World) -> None:
    world.activate_pedestrian(0, 1.7)
    world.set_pedestrians(np.array([0]), np.array([[0.0, 3.95]]), np.zeros(1), np.zeros((1, 3)))
    world.step()
    assert world.data.ncon == 4  # the wheels and casters on the floor only


def test_gaze_points_at_the_target(world: World) -> None:
    robot_world = Stepper(world)
    world.reset(robot_pose=(0.0, 0.0, 0.7))
    target = np.array([1.2, 1.5, 1.55])
    robot_world.actuators.apply(RobotCommand(gaze_target=target))
    robot_world.drive(400)
    to_target = target - world.head_position()
    cos = world.gaze_direction() @ to_target / np.linalg.norm(to_target)
    assert math.degrees(math.acos(min(cos, 1.0))) < 1.0
    robot_world.actuators.apply(RobotCommand(gaze_target=None))
    robot_world.drive(400)
    yaw = world.robot_pose()[2]
    np.testing.assert_allclose(world.gaze_direction(), [math.cos(yaw), math.sin(yaw), 0], atol=0.01)


def test_flyer_follows_the_clip_then_the_pedestrian_hand(world: World) -> None:
    robot_world = Stepper(world)
    robot_world.actuators.apply(RobotCommand(v=0.5, omega=0.3, arm_extension=1.0, hand_height=1.0))
    robot_world.drive(300)
    clip = world.hand_position()
    assert np.linalg.norm(world.flyer_position() - clip) < 0.11  # the sheet hangs from the clip
    flyer_body = world.model.body("flyer").mocapid[0]
    robot_world.drive()
    # The flyer's mocap body is placed at the holder before every step.
    assert np.linalg.norm(world.data.mocap_pos[flyer_body] - world.flyer_position()) < 0.01
    world.activate_pedestrian(1, 1.6)
    hand = np.array([[2.0, 2.0, 1.0]])
    world.set_pedestrians(np.array([1]), np.array([[2.3, 2.0]]), np.array([math.pi]), hand)
    world.give_flyer_to(1)
    robot_world.drive()
    assert world.flyer_holder() == 1
    assert np.linalg.norm(world.flyer_position() - hand[0]) < 0.11
    assert world.flyer_position()[2] < hand[0, 2]  # it hangs below the pedestrian's hand
    world.attach_flyer_to_clip()
    assert world.flyer_holder() is None


def test_nan_is_a_physics_error(world: World, tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    world.data.qvel[0] = np.nan
    with pytest.raises(PhysicsError):
        world.step()


def test_pedestrian_height_outside_range_is_rejected(world: World) -> None:
    with pytest.raises(ValueError):
        world.activate_pedestrian(0, 3.0)
    with pytest.raises(IndexError):
        world.activate_pedestrian(9, 1.7)


def test_geometry_drives_the_walls() -> None:
    w = World(geometry=Geometry(length=6.0, width=4.0, openings=()), n_pedestrians=0)
    f = _wall_faces(w)
    assert (f["east"] - f["west"], f["north"] - f["south"]) == pytest.approx((6.0, 4.0))


def test_unknown_camera_is_a_user_error(world: World) -> None:
    with pytest.raises(UserError):
        world.render("no_such_camera")


@needs_backend
def test_cameras_render(world: World) -> None:
    # With a backend configured, a failure to render is a failure, not a skip.
    for camera in ("top_down", "tracking", "robot_eye"):
        image = world.render(camera, 160, 120)
        assert image.shape == (120, 160, 3) and image.std() > 1.0


def test_view_without_a_display_says_so(monkeypatch, capsys) -> None:
    from handing_sim.viz import viewer

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(viewer.sys, "platform", "linux")
    assert viewer.view(None) == 2
    assert "needs a display" in capsys.readouterr().err


def test_view_of_a_missing_scenario_is_exit_2(capsys) -> None:
    from handing_sim.viz import viewer

    assert viewer.view("no_such_scenario.toml") == 2
    err = capsys.readouterr().err
    assert "no_such_scenario.toml" in err and err.count("\n") == 1


def test_a_pedestrian_walking_into_the_robot_bumps_it_but_cannot_topple_it(world: World) -> None:
    robot_world = Stepper(world)
    world.activate_pedestrian(0, 1.85)
    robot_world.actuators.apply(RobotCommand(arm_extension=1.0, hand_height=1.1))
    touched, lowest = 0, 1.0
    for i in range(int(3.0 / world.dt)):
        x = -2.0 + 1.5 * world.dt * (i + 1)  # 1.5 m/s straight through the robot
        world.set_pedestrians(
            np.array([0]), np.array([[x, 0.1]]), np.zeros(1), np.array([[x + 0.3, 0.1, 1.0]])
        )
        robot_world.drive()
        touched += 0 in world.robot_pedestrian_contacts()
        lowest = min(lowest, world.robot_up()[2])
    assert touched > 0
    assert lowest > math.cos(math.radians(5))
    assert np.linalg.norm(world.robot_pose()[:2]) < 0.5


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_island_discovery_off_changes_no_float(seed: int) -> None:
    # assets/robovie.xml turns MuJoCo's island discovery off for speed: with one kinematic tree
    # with dofs (the robot), the one island's solve is the whole model's. Stepped both ways,
    # the robot driving and swinging its arm into a pedestrian beside a wall (contacts with
    # the floor, a person, a wall and the joints' limits), the states are the same bit for bit.
    import mujoco

    rng = np.random.default_rng(seed)
    yaw = float(rng.uniform(-3, 3))
    worlds = []
    for islands in (False, True):
        w = World(n_pedestrians=2)
        if islands:
            w.model.opt.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
        w.reset((5.72, -3.72, yaw))  # its chassis (0.3 m) 2 cm into two walls
        w.activate_pedestrian(0, 1.7)
        xy = np.array([[5.25, -3.25], [0.0, 0.0]])
        w.set_pedestrians(np.arange(2), xy, np.zeros(2), np.c_[xy, [0.9, 0.9]])
        worlds.append((w, Stepper(w)))
    assert worlds[0][0].model.opt.disableflags & int(mujoco.mjtDisableBit.mjDSBL_ISLAND)
    touched = 0
    for _ in range(30):
        command = RobotCommand(v=float(rng.uniform(-0.7, 0.7)), omega=float(rng.uniform(-1, 1)))
        arm = rng.uniform(-2.0, 2.0, size=4)
        for _, stepper in worlds:
            stepper.actuators.apply(command)
            stepper.actuators.arm_target = stepper.actuators.arm_target * 0.0 + arm
            stepper.drive(20)
        (a, _), (b, _) = worlds
        assert a.data.ncon == b.data.ncon
        touched = max(touched, a.data.ncon)
        for name in ("qpos", "qvel", "qacc", "qacc_warmstart", "efc_force"):
            assert getattr(a.data, name).tobytes() == getattr(b.data, name).tobytes(), name
    assert touched > 4  # besides the wheels and casters: walls or the person
