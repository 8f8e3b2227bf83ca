"""The office model: compiles for 1..3 couriers, runs without MuJoCo warnings, matches the spec."""
import mujoco as mj
import numpy as np
import pytest

from hdca_mj.suite import courier

TARGETS = ["mail_room", "payroll", "supply_cabinet", "admin_office", "child_pickup"]


def make_physics(n):
    return courier.Physics.from_xml_string(*courier.get_model_and_assets(n))


@pytest.mark.parametrize("n", [1, 2, 3])
def test_random_wheel_controls_raise_no_warnings(n):
    physics = make_physics(n)
    m, d = physics.model.ptr, physics.data.ptr
    rng = np.random.default_rng(n)
    starts = [(0.0, 18.0), (12.0, 6.0), (18.0, 0.0)]
    for k in range(n):
        physics.place_courier(k, *starts[k], yaw=rng.uniform(-np.pi, np.pi))
    for _ in range(40):                       # 40 x 50 = 2000 steps, new controls every 0.25 s
        d.ctrl[:] = rng.uniform(-30.0, 30.0, size=m.nu)
        mj.mj_step(m, d, 50)
    assert d.warning.number.sum() == 0, dict(zip(mj.mjtWarning.__members__, d.warning.number))
    assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))
    poses = physics.courier_poses()
    # Nobody went through a wall (inner faces at -1 and 19) or into a block, or tipped over.
    assert np.all(np.abs(poses[:, :2] - 9.0) < 10.0 - 0.18 + 0.01)
    # (the chassis circle: the footprint circle also holds the wheels, which may touch)
    assert np.all(physics.clearances() + physics.footprint_radius - physics.robot_radius > -0.01)
    assert np.all(np.abs(d.qpos[physics._qpos_idx[:, 2]] - 0.06) < 0.02)  # pylint: disable=protected-access


@pytest.mark.parametrize("n", [1, 2, 3])
def test_couriers_removed(n):
    physics = make_physics(n)
    model = physics.model
    assert physics.n_couriers() == n
    assert model.nu == 2 * n
    assert model.nsensor == n * (4 + len(TARGETS))
    names = [model.id2name(i, "body") for i in range(model.nbody)]
    assert [b for b in names if b.startswith("courier") and "_" not in b] == [
        f"courier{k}" for k in range(n)]
    assert model.ncam == 1 + 2 * n        # top, and per courier its track and ego cameras
    assert mj.mj_name2id(model.ptr, mj.mjtObj.mjOBJ_CAMERA, "top") >= 0


def test_menagerie_section_order_and_options():
    import xml.etree.ElementTree as ET
    root = ET.fromstring(courier.get_model_and_assets(3)[0])
    order = [c.tag for c in root]
    assert order == ["compiler", "option", "statistic", "visual", "default", "asset",
                     "worldbody", "contact", "actuator", "sensor", "custom"]
    option = root.find("option")
    assert option.get("timestep") == "0.005" and option.get("integrator") == "implicitfast"


def test_geometry():
    physics = make_physics(3)
    named = physics.named
    xpos, size = named.data.geom_xpos, named.model.geom_size
    # Office blocks 4 m long (hallways 2 m wide), centred between the intersections.
    for r in range(3):
        for c in range(3):
            np.testing.assert_allclose(xpos[f"block_{r}{c}"], [6 * c + 3, 15 - 6 * r, 0.5])
            np.testing.assert_allclose(size[f"block_{r}{c}"], [2.0, 2.0, 0.5])
    # Wall inner faces at -1 and 19; the walls are 0.2 thick and close the corners.
    assert xpos["wall_north"][1] - size["wall_north"][1] == pytest.approx(19.0)
    assert xpos["wall_south"][1] + size["wall_south"][1] == pytest.approx(-1.0)
    assert xpos["wall_east"][0] - size["wall_east"][0] == pytest.approx(19.0)
    assert xpos["wall_west"][0] + size["wall_west"][0] == pytest.approx(-1.0)
    for wall, axis in [("wall_north", 0), ("wall_south", 0), ("wall_east", 1), ("wall_west", 1)]:
        assert size[wall][1 - axis] == pytest.approx(0.1)
        assert xpos[wall][axis] - size[wall][axis] == pytest.approx(-1.2)
        assert xpos[wall][axis] + size[wall][axis] == pytest.approx(19.2)
    # Obstacles 0.4 x 0.4, flush against one side of their hallway: 1.6 m remain.
    for obstacle, (x, y) in {"obstacle_0": (9.0, 6.8), "obstacle_1": (11.2, 15.0),
                             "obstacle_2": (9.0, -0.8)}.items():
        np.testing.assert_allclose(xpos[obstacle][:2], [x, y])
        np.testing.assert_allclose(size[obstacle], [0.2, 0.2, 0.3])
    assert (xpos["block_11"][1] - 2.0) - (xpos["obstacle_0"][1] + 0.2) == pytest.approx(0.0)
    assert (xpos["obstacle_0"][1] - 0.2) - 5.0 == pytest.approx(1.6)
    assert (xpos["obstacle_1"][0] - 0.2) - (xpos["block_01"][0] + 2.0) == pytest.approx(0.0)
    assert 13.0 - (xpos["obstacle_1"][0] + 0.2) == pytest.approx(1.6)
    assert (xpos["obstacle_2"][1] - 0.2) == pytest.approx(-1.0)           # on the south wall
    assert 1.0 - (xpos["obstacle_2"][1] + 0.2) == pytest.approx(1.6)
    sites = {"mail_room": (17.0, 3.0), "payroll": (3.0, 11.0), "supply_cabinet": (-1.0, 8.0),
             "admin_office": (1.0, 10.0), "child_pickup": (15.0, 17.0)}
    np.testing.assert_allclose(physics.target_positions(), [sites[t] for t in TARGETS])


# Each target: the face it is on (geom, face normal axis, sign of the normal).
TARGET_FACES = {"mail_room": ("block_22", 0, +1), "payroll": ("block_10", 1, +1),
                "supply_cabinet": ("wall_west", 0, +1), "admin_office": ("block_10", 0, -1),
                "child_pickup": ("block_02", 1, +1)}


@pytest.mark.parametrize("target", TARGETS)
def test_target_squares_lie_flat_on_their_faces(target):
    physics = make_physics(1)
    named = physics.named
    geom, axis, sign = TARGET_FACES[target]
    site = f"target_{target}"
    pos = named.data.site_xpos[site]
    half = named.model.site_size[site]
    np.testing.assert_allclose(named.data.site_xmat[site], np.eye(3).ravel())
    assert physics.model.site_type[physics.model.name2id(site, "site")] == mj.mjtGeom.mjGEOM_BOX
    # The site position is on the face, within the face.
    face = named.data.geom_xpos[geom][axis] + sign * named.model.geom_size[geom][axis]
    assert pos[axis] == pytest.approx(face)
    along = 1 - axis
    assert abs(pos[along] - named.data.geom_xpos[geom][along]) + half[along] <= (
        named.model.geom_size[geom][along])
    # A square flat on the face: thin along the normal, as wide as it is tall; on the floor
    # and lower than the blocks and walls.
    assert half[along] == pytest.approx(half[2])
    assert half[axis] < half[along]
    assert pos[2] - half[2] == pytest.approx(0.0) and pos[2] + half[2] < 1.0
    # It sticks out of the face so the top camera sees it: at least 0.15 m.
    assert half[axis] >= 0.15
    # Its approach point on the hallway centre line is 1.0 m in front of the face.
    approach = np.array(dict(zip(courier.load_world().targets, courier.load_world().approach))[target])
    normal = np.zeros(2)
    normal[axis] = sign
    np.testing.assert_allclose(approach, pos[:2] + 1.0 * normal)
    assert physics.clearance_at([approach])[0] == pytest.approx(1.0 - physics.footprint_radius)


def test_pen_targets_face_each_other_across_the_west_hallway():
    physics = make_physics(1)
    supply, admin = physics.target_positions()[[2, 3]]
    assert admin[0] - supply[0] == pytest.approx(2.0)         # across the 2 m hallway
    assert admin[1] - supply[1] == pytest.approx(2.0)         # 2 m apart along it
    # No point is within the service radius (1.2 m) of both.
    assert np.hypot(*(admin - supply)) > 2 * 1.2


def test_top_camera_sees_the_whole_office():
    physics = make_physics(1)
    cam = physics.model.name2id("top", "camera")
    model = physics.model.ptr
    assert model.cam_projection[cam] == mj.mjtProjection.mjPROJ_ORTHOGRAPHIC
    np.testing.assert_allclose(physics.data.cam_xmat[cam], np.eye(3).ravel())   # looks down
    center = physics.data.cam_xpos[cam]
    height = model.cam_fovy[cam]                   # orthographic: the visible height in m
    width = height * model.vis.global_.offwidth / model.vis.global_.offheight
    # x, y in [-1.2, 19.2] (the walls' outer faces) in view; the height, the tighter
    # dimension at 4:3, not much more than that.
    assert center[0] - width / 2 <= -1.2 and center[0] + width / 2 >= 19.2
    assert center[1] - height / 2 <= -1.2 and center[1] + height / 2 >= 19.2
    assert height <= 20.4 * 1.05
    # The floor covers the office and its walls.
    floor = physics.named.model.geom_size["floor"]
    fpos = physics.named.data.geom_xpos["floor"]
    assert fpos[0] - floor[0] <= -1.2 and fpos[0] + floor[0] >= 19.2
    assert fpos[1] - floor[1] <= -1.2 and fpos[1] + floor[1] >= 19.2


def test_office_map_is_plain_data():
    import json
    physics = make_physics(1)
    omap = physics.world_map()
    json.dumps(omap)                          # plain Python only
    assert list(omap["targets"]) == TARGETS
    assert len(omap["intersections"]) == 16
    assert omap["intersections"]["I00"] == [0.0, 18.0]
    assert omap["intersections"]["I33"] == [18.0, 0.0]
    ao, sc = omap["targets"]["admin_office"], omap["targets"]["supply_cabinet"]
    assert (ao["site"], ao["approach"], ao["errand"]) == ([1.0, 10.0], [0.0, 10.0], "get_pens")
    assert (sc["site"], sc["approach"], sc["errand"]) == ([-1.0, 8.0], [0.0, 8.0], "get_pens")
    assert len(omap["hallways"]) == 24
    for key, value in {"hallway_width": 2.0, "block_length": 4.0, "pitch": 6.0,
                       "robot_radius": 0.18, "footprint_radius": 0.21,
                       "axle_track": 0.30, "wheel_radius": 0.06,
                       "wheel_speed_limit": 30.0}.items():
        assert omap[key] == pytest.approx(value), key
    assert len(omap["obstacles"]) == 16
    names = {o["name"] for o in omap["obstacles"]}
    assert {"block_10", "wall_east", "obstacle_2"} <= names
    # Approach points lie on hallway centre lines 1.0 m in front of the sites.
    for t in omap["targets"].values():
        assert np.hypot(*np.subtract(t["site"], t["approach"])) == pytest.approx(1.0)
        assert any(abs(v % 6.0) < 1e-9 for v in t["approach"])     # on a centre line
    # The block and the hallway sizes agree with the office: pitch = block + hallway.
    assert omap["block_length"] + omap["hallway_width"] == pytest.approx(omap["pitch"])
    block = next(o for o in omap["obstacles"] if o["name"] == "block_11")
    assert block["half_size"] == [omap["block_length"] / 2] * 2


def test_accessors():
    physics = make_physics(3)
    physics.place_courier(0, 3.0, 12.0, 0.0)
    physics.place_courier(1, 6.0, 9.0, np.pi / 2)
    physics.place_courier(2, 9.0, 6.0, -2.5)
    poses = physics.courier_poses()
    np.testing.assert_allclose(poses, [[3, 12, 0], [6, 9, np.pi / 2], [9, 6, -2.5]], atol=1e-12)
    # Target offsets from the sensors = world offsets rotated into the courier frame.
    world = physics.target_positions()
    offsets = physics.target_offsets()
    for k, (x, y, yaw) in enumerate(poses):
        c, s = np.cos(yaw), np.sin(yaw)
        expected = (world - [x, y]) @ np.array([[c, -s], [s, c]])
        np.testing.assert_allclose(offsets[k], expected, atol=1e-9)
    # Courier 0 at (3, 12) facing east: the payroll target is 1.0 m to its right.
    np.testing.assert_allclose(offsets[0, 1], [0.0, -1.0], atol=1e-9)
    # Courier 1 at (6, 9) facing north: payroll (3, 11) is 2 m ahead and 3 m to the left.
    np.testing.assert_allclose(offsets[1, 1], [2.0, 3.0], atol=1e-9)
    # Obstacle offsets: nearest first; courier 0 in hallway y=12: block faces 1.0 away,
    # the one to the left (block_00, north) first, then the one to the right (block_10).
    obst = physics.obstacle_offsets()
    assert obst.shape == (3, 6, 2)
    dist = np.linalg.norm(obst, axis=-1)
    assert np.all(np.diff(dist, axis=1) >= -1e-12)
    np.testing.assert_allclose(obst[0, :2], [[0.0, 1.0], [0.0, -1.0]], atol=1e-9)
    # Courier 2 at (9, 6) in hallway y = 6: obstacle_0 (south face at y = 6.6) is nearest.
    np.testing.assert_allclose(dist[2, 0], 0.6, atol=1e-9)
    np.testing.assert_allclose(physics.clearances(), dist[:, 0] - physics.footprint_radius)
    # Brute force comparison against every static box.
    for k, (x, y, yaw) in enumerate(poses):
        brute = []
        for o in physics.world_map()["obstacles"]:
            lo = np.subtract(o["center"], o["half_size"])
            hi = np.add(o["center"], o["half_size"])
            brute.append(np.clip([x, y], lo, hi) - [x, y])
        brute = np.array(brute)
        brute = brute[np.argsort(np.linalg.norm(brute, axis=1), kind="stable")[:6]]
        c, s = np.cos(yaw), np.sin(yaw)
        np.testing.assert_allclose(np.linalg.norm(obst[k], axis=1),
                                   np.linalg.norm(brute, axis=1), atol=1e-9)
        np.testing.assert_allclose(obst[k][0], brute[0] @ np.array([[c, -s], [s, c]]),
                                   atol=1e-9)
    assert physics.wall_contacts().tolist() == [0, 0, 0]
    physics.set_wheel_speeds(1, 3.0, -2.0)
    np.testing.assert_array_equal(physics.named.data.ctrl[["courier1_left", "courier1_right"]],
                                  [3.0, -2.0])


def test_wall_contacts_counts_pushing_into_a_block():
    physics = make_physics(2)
    physics.place_courier(0, 3.0, 12.0, np.pi / 2)      # faces north, block_00 1.0 ahead
    physics.place_courier(1, 9.0, 12.0, -np.pi / 2)     # faces south, block_11 1.0 ahead
    m, d = physics.model.ptr, physics.data.ptr
    d.ctrl[:] = 10.0
    mj.mj_step(m, d, 400)
    contacts = physics.wall_contacts()
    assert np.all(contacts >= 1), contacts
    assert np.all(physics.clearances() < 0.01)


def test_top_camera_frame_shows_targets_and_couriers(opengl):
    """Render the top camera (dm-control picks the OpenGL backend; skipped without one)."""
    physics = make_physics(3)
    colours = [(0.85, 0.1, 0.1), (0.1, 0.25, 0.9), (0.1, 0.7, 0.15)]
    places = [(0.0, 13.0, np.pi / 2), (9.0, 12.0, 0.0), (12.0, 3.0, -np.pi / 2)]
    for k, (x, y, yaw) in enumerate(places):
        physics.place_courier(k, x, y, yaw)
    image = physics.render(480, 640, camera_id="top").astype(float) / 255.0
    cam = physics.model.name2id("top", "camera")
    center = physics.data.cam_xpos[cam]
    height = physics.model.cam_fovy[cam]
    scale = 480 / height                                  # pixels per metre

    def pixel(x, y):
        return int(240 - (y - center[1]) * scale), int(320 + (x - center[0]) * scale)

    # Each target: a white strip just in front of its face.
    for target in TARGETS:
        geom, axis, sign = TARGET_FACES[target]
        site = np.array(physics.named.data.site_xpos[f"target_{target}"][:2])
        site[axis] += sign * 0.1
        row, col = pixel(*site)
        assert np.all(image[row, col] > 0.9), (target, image[row, col])
    # Each courier: its colour at the edge of its halo (the centre has the mast and pips).
    for (x, y, _), colour in zip(places, colours):
        row, col = pixel(x + 0.25, y + 0.1)
        np.testing.assert_allclose(image[row, col], colour, atol=0.2)
    # The obstacles are black, the blocks not.
    row, col = pixel(9.0, 6.8)
    assert np.all(image[row, col] < 0.1)
    row, col = pixel(9.0, 9.0)
    assert image[row, col].mean() > 0.4


@pytest.mark.parametrize("k", [1, 6, 16, 20])
def test_obstacle_offsets_match_brute_force_everywhere(k):
    """Random points (in hallways, inside boxes, on 0.1 m grid lines, far outside), random
    headings: the k nearest box points, nearest first, ties in world_map order."""
    physics = make_physics(1)
    boxes = physics.world_map()["obstacles"]
    lo = np.array([np.subtract(b["center"], b["half_size"]) for b in boxes])
    hi = np.array([np.add(b["center"], b["half_size"]) for b in boxes])
    rng = np.random.default_rng(k)
    points = np.concatenate([rng.uniform(-1.5, 19.5, (600, 2)),
                             np.round(rng.uniform(-1.5, 19.5, (300, 2)), 1),
                             rng.uniform(-40.0, 40.0, (100, 2))])
    for (x, y), yaw in zip(points, rng.uniform(-np.pi, np.pi, len(points))):
        physics.place_courier(0, x, y, yaw, forward=False)
        got = physics.obstacle_offsets(k)[0]
        off = np.clip([x, y], lo, hi) - [x, y]
        order = np.argsort(np.hypot(*off.T), kind="stable")[:k]
        c, s = np.cos(yaw), np.sin(yaw)
        np.testing.assert_allclose(got, off[order] @ np.array([[c, -s], [s, c]]), atol=1e-9,
                                   err_msg=str((x, y, yaw)))


def test_couriers_touch_each_other_and_count_apart_from_walls():
    physics = make_physics(2)
    physics.place_courier(0, 11.0, 12.0, 0.0)           # nose to nose, 1 m apart
    physics.place_courier(1, 12.0, 12.0, np.pi)
    m, d = physics.model.ptr, physics.data.ptr
    d.ctrl[:] = 10.0
    mj.mj_step(m, d, 300)
    assert np.all(physics.courier_contacts() >= 1), physics.courier_contacts()
    assert physics.wall_contacts().tolist() == [0, 0]
    x0, x1 = physics.courier_poses()[:, 0]
    assert x1 - x0 > 0.3, "they stop against each other, not through"
