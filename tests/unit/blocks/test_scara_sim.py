"""The simulated pick-and-place cell of issue 17 (seed paper 004): ScaraPlant (a SCARA's
kinematics, joint motion and command interface), TableWorld (boxes the gripper picks,
carries and drops) and PickReport (the run's table).

Expected values are worked out here by hand or by formulas other than the blocks': the
forward kinematics at written-out configurations, inverse kinematics by the law of
cosines at the shoulder (the block uses the atan2 form), tick counts from distance /
speed, carried poses by rotating the grip offset by hand."""
import csv
import math

import numpy as np
import pytest
from servolink.blocks.sim.scara_plant import arm_angles, tool_pose
from servolink.runtime.api.errors import GraphError
from servolink.runtime.api.testing import make_block, simulate
from servolink.runtime.build.compiler import compile_file
from servolink.runtime.run.scheduler import Simulator

L1, L2 = 400.0, 250.0  # ScaraPlant's default links
PARKED = [400.0, 250.0, 0.0, 0.0]  # its default initial pose: joints (0, 90, 0, wrist 90)


def run_plant(commands, **params):
    """Outputs per tick of a ScaraPlant at Ts = 0.1 s fed one (target, grip, seq) a tick."""
    plant = make_block("ScaraPlant", Ts=0.1, **params)
    return plant, simulate(plant, commands)


# -- kinematics -------------------------------------------------------------------------
def test_forward_kinematics_at_configurations_worked_by_hand():
    # theta1 0, theta2 90: link 1 along +X (400, 0), link 2 along +Y: (400, 250); the
    # wrist at 90 cw undoes the arm's 90 ccw: roll 0 (the parked pose)
    assert tool_pose([0, 90, -100, 90], L1, L2) == pytest.approx([400, 250, -100, 0], abs=1e-12)
    # theta1 30, theta2 60: (400 cos 30, 400 sin 30) + 250 (cos 90, sin 90)
    # = (346.4101615, 200 + 250); roll = 0 - 30 - 60 = -90
    assert tool_pose([30, 60, 0, 0], L1, L2) == pytest.approx(
        [346.41016151377545, 450.0, 0.0, -90.0], abs=1e-12)
    # theta1 90, theta2 -90: (0, 400) + 250 (cos 0, sin 0) = (250, 400); roll 10 - 0 = 10
    assert tool_pose([90, -90, -50, 10], L1, L2) == pytest.approx([250, 400, -50, 10],
                                                                   abs=1e-12)


def law_of_cosines(x, y, elbow_sign):
    """(theta1, theta2) from the triangle base-elbow-tool: the angle at the elbow gives
    |theta2| = 180 - angle, the angle at the shoulder beta gives theta1 = phi -+ beta."""
    r = math.hypot(x, y)
    elbow = math.acos((L1 ** 2 + L2 ** 2 - r ** 2) / (2 * L1 * L2))
    beta = math.acos((L1 ** 2 + r ** 2 - L2 ** 2) / (2 * L1 * r))
    theta1 = math.atan2(y, x) - elbow_sign * beta
    return (math.degrees(theta1) + 180.0) % 360.0 - 180.0, \
        elbow_sign * (180.0 - math.degrees(elbow))


@pytest.mark.parametrize("elbow_sign", [1.0, -1.0])
def test_inverse_then_forward_kinematics_round_trip(elbow_sign):
    points = 0
    for radius in np.linspace(160.0, 645.0, 9):      # inside the annulus 150 .. 650 mm
        for angle in np.arange(-170.0, 180.0, 20.0):
            x, y = radius * math.cos(math.radians(angle)), radius * math.sin(math.radians(angle))
            theta1, theta2 = arm_angles(x, y, L1, L2, elbow_sign)
            assert math.copysign(1.0, theta2) == elbow_sign
            assert (theta1, theta2) == pytest.approx(law_of_cosines(x, y, elbow_sign),
                                                     abs=1e-9)
            pose = tool_pose([theta1, theta2, -100.0, 40.0], L1, L2)
            assert pose[:2] == pytest.approx([x, y], abs=1e-9)
            points += 1
    assert points == 9 * 18
    assert arm_angles(651.0, 0.0, L1, L2, 1.0) is None   # beyond L1 + L2
    assert arm_angles(149.0, 0.0, L1, L2, 1.0) is None   # inside L1 - L2


def test_the_block_reaches_its_targets_with_either_elbow():
    # (300, 400): r = 500, |theta2| = 180 - acos((400^2 + 250^2 - 500^2) / (2 400 250))
    # = 82.0968 deg; beta = acos((400^2 + 500^2 - 250^2) / (2 400 500)) = 29.6863 deg
    for elbow, sign in (("righty", 1.0), ("lefty", -1.0)):
        plant, out = run_plant([([300.0, 400.0, -120.0, 25.0], 0, 1)] * 40, elbow=elbow)
        pose, gripper, done, fault, joints = out[-1]
        assert (done, fault, gripper) == (1, 0, 0.0)
        assert pose == pytest.approx([300.0, 400.0, -120.0, 25.0], abs=1e-9)
        assert joints[:2] == pytest.approx(law_of_cosines(300.0, 400.0, sign), abs=1e-9)
        assert joints[1] == pytest.approx(sign * 82.09679227, abs=1e-7)
        assert joints[0] == pytest.approx(53.13010235 - sign * 29.68629523, abs=1e-7)
        # the wrist turns by roll + theta1 + theta2 (clockwise positive, riding on the arm)
        assert joints[3] == pytest.approx(25.0 + joints[0] + joints[1], abs=1e-9)


def test_joint_limits_and_the_elbow_choice():
    # at 175 deg from +X, r = 500: righty theta1 = 175 - 29.69 = 145.3 (inside +-150),
    # lefty theta1 = 175 + 29.69 = 204.7 = -155.3 (outside): fault 2, nothing moves
    target = [500 * math.cos(math.radians(175)), 500 * math.sin(math.radians(175)), 0.0, 0.0]
    _, out = run_plant([(target, 0, 1)] * 30, elbow="righty")
    assert out[-1][2:4] == (1, 0) and out[-1][4][0] == pytest.approx(175 - 29.68629523, abs=1e-7)
    _, out = run_plant([(target, 0, 1)] * 30, elbow="lefty")
    assert all(o[2:4] == (0, 2) for o in out[1:])
    assert out[-1][0] == pytest.approx(PARKED, abs=1e-9)
    # r = 160 (reachable: >= 150) needs |theta2| = 180 - acos((160000 + 62500 - 25600) /
    # 200000) = 169.9 deg, past the elbow's 145
    _, out = run_plant([([160.0, 0.0, 0.0, 0.0], 0, 1)] * 3)
    assert out[-1][2:4] == (0, 2)
    # a narrower elbow range takes the 82.1 deg solution out too
    # (parked at (600, 0): |theta2| = acos((360000 - 222500) / 200000) = 46.6 deg)
    _, out = run_plant([([300.0, 400.0, 0.0, 0.0], 0, 1)] * 3, theta2_range_deg=[-80, 80],
                       initial_pose=[600.0, 0.0, 0.0, 0.0])
    assert out[-1][2:4] == (0, 2)


def test_the_wrist_takes_the_turn_nearest_to_where_it_is():
    # parked: wrist 90. Roll 0 at joints (0, 90) again needs wrist 90 (+- 360): no motion.
    # Roll 180 at the same place needs 270 = -90 (+360 k): inside [-180, 180] only -90.
    _, out = run_plant([([400.0, 250.0, 0.0, 180.0], 0, 1)] * 12)
    assert out[-1][4][3] == pytest.approx(-90.0) and out[-1][0][3] == pytest.approx(180.0)
    # 180 deg at 180 deg/s: 1 s, done at tick 10, not before
    assert [o[2] for o in out[9:11]] == [0, 1]
    # a wrist range of [0, 90] holds neither 270 nor -90: fault 2
    _, out = run_plant([([400.0, 250.0, 0.0, 180.0], 0, 1)] * 3, wrist_range_deg=[0, 90])
    assert out[-1][3] == 2


# -- motion ------------------------------------------------------------------------------
def test_a_90_degree_move_at_45_deg_per_s_takes_2_s():
    # joints (0, 90) -> (90, 90): the tool goes to 400 (cos 90, sin 90) + 250 (cos 180,
    # sin 180) = (-250, 400); keeping the wrist at 90 means roll 90 - 90 - 90 = -90
    plant, out = run_plant([([-250.0, 400.0, 0.0, -90.0], 0, 1)] * 25,
                           theta1_speed_deg_s=45.0, grip_s=0.0)
    shoulder = [o[4][0] for o in out]
    assert shoulder[:21] == pytest.approx([4.5 * k for k in range(21)], abs=1e-9)
    done = [o[2] for o in out]
    assert done.index(1) == 20  # 20 ticks of 0.1 s after the tick that read seq 1
    assert out[20][0] == pytest.approx([-250.0, 400.0, 0.0, -90.0], abs=1e-9)
    assert [o[4][1] for o in out] == pytest.approx([90.0] * 25)  # the elbow stays


def test_joints_start_together_then_the_gripper_takes_grip_s():
    # theta1 90 deg at 45 deg/s (2 s) while Z goes 0 -> -100 at 200 mm/s (0.5 s); then
    # the gripper closes in 0.5 s: closed, and done, at 2.5 s = tick 25
    _, out = run_plant([([-250.0, 400.0, -100.0, -90.0], 1, 1)] * 30,
                       theta1_speed_deg_s=45.0, grip_s=0.5)
    z = [o[4][2] for o in out]
    assert z[:6] == pytest.approx([0, -20, -40, -60, -80, -100]) and z[6] == -100.0
    gripper = [o[1] for o in out]
    done = [o[2] for o in out]
    assert gripper.index(1.0) == 25 and done.index(1) == 25
    assert out[20][0] == pytest.approx([-250.0, 400.0, -100.0, -90.0], abs=1e-9)
    # a second command that keeps the gripper closed does not wait grip_s: Z -100 -> -50
    # at 200 mm/s is 0.25 s: done at the third tick after the one reading seq 2
    commands = [([-250.0, 400.0, -100.0, -90.0], 1, 1)] * 30 + \
        [([-250.0, 400.0, -50.0, -90.0], 1, 2)] * 5
    _, out = run_plant(commands, theta1_speed_deg_s=45.0, grip_s=0.5)
    assert [o[2] for o in out[30:]] == [1, 1, 1, 2, 2] and out[-1][1] == 1.0


def test_a_new_seq_abandons_the_command_in_progress():
    # seq 1 to theta1 = 90 at 45 deg/s; at tick 10 (theta1 = 45) seq 2 sends it back to
    # the parked pose: 45 deg, 1 s more, done = 2 at tick 20; done never shows 1
    commands = [([-250.0, 400.0, 0.0, -90.0], 0, 1)] * 10 + [(PARKED, 0, 2)] * 15
    _, out = run_plant(commands, theta1_speed_deg_s=45.0)
    shoulder = [o[4][0] for o in out]
    assert shoulder[10] == pytest.approx(45.0) and shoulder[15] == pytest.approx(22.5)
    done = [o[2] for o in out]
    assert 1 not in done and done.index(2) == 20
    assert out[20][0] == pytest.approx(PARKED, abs=1e-9)


# -- faults ------------------------------------------------------------------------------
def test_refused_targets_set_a_fault_and_are_not_executed():
    ok = [300.0, 400.0, -100.0, 0.0]
    steps = [(ok, 0, 1)] * 20                                 # executed: done 1
    steps += [([700.0, 0.0, -100.0, 0.0], 0, 2)] * 5          # beyond 650 mm: fault 1
    steps += [([300.0, 400.0, -220.5, 0.0], 0, 3)] * 5        # below -220: fault 3
    steps += [([300.0, 400.0, 5.0, 0.0], 0, 4)] * 5           # above the top: fault 3
    steps += [([300.0, math.nan, -100.0, 0.0], 0, 5)] * 5     # NaN: fault 4
    steps += [(ok, math.nan, 6)] * 5                          # NaN grip: fault 4
    steps += [([300.0, 400.0, -220.0, 0.0], 1, 7)] * 20       # -220 exactly: executed
    _, out = run_plant(steps)
    faults = [o[3] for o in out]
    done = [o[2] for o in out]
    for first, code in ((21, 1), (26, 3), (31, 3), (36, 4), (41, 4)):
        assert faults[first:first + 5] == [code] * 5
        assert done[first:first + 5] == [1] * 5
        assert out[first + 4][0] == pytest.approx(ok, abs=1e-9)  # never moved
    assert faults[46:] == [0] * 19 and done[-1] == 7
    assert out[-1][0] == pytest.approx([300.0, 400.0, -220.0, 0.0], abs=1e-9)
    assert out[-1][1] == 1.0
    # a higher z_min moves the floor
    _, out = run_plant([([300.0, 400.0, -150.0, 0.0], 0, 1)] * 2, z_min_mm=-100.0)
    assert out[-1][3] == 3


def test_bad_parameters_and_inputs_name_the_block_and_parameter():
    with pytest.raises(GraphError) as info:
        make_block("ScaraPlant", initial_pose=[700.0, 0.0, 0.0, 0.0])
    assert info.value.param == "initial_pose" and "out of reach" in str(info.value)
    with pytest.raises(GraphError) as info:
        make_block("ScaraPlant", z_min_mm=-260.0)
    assert info.value.param == "z_min_mm" and "[-249, 0]" in str(info.value.hint)
    with pytest.raises(GraphError) as info:
        run_plant([([1.0, 2.0, 3.0], 0, 1)])
    assert "test_scaraplant" in str(info.value) and "[X, Y, Z, roll]" in str(info.value)


# -- the world ---------------------------------------------------------------------------
BOX = {"center_mm": [200.0, 500.0], "size_mm": [60.0, 30.0], "height_mm": 40.0,
       "yaw_deg": 30.0}
# its top at -249 + 40 = -209; the short side at 120 deg, so the grasping roll is
# 18 - 120 = -102, the same line as 78
GRASP = [200.0, 500.0, -219.0, 78.0]


def close_at(pose, **params):
    """The world's outputs a tick after the gripper closes at pose (open the tick before)."""
    world = make_block("TableWorld", **{"objects": [BOX], **params})
    return simulate(world, [(pose, 0.0), (pose, 1.0), (pose, 1.0)])[-1]


def moved(pose, dx=0.0, dy=0.0, dz=0.0, droll=0.0):
    return [pose[0] + dx, pose[1] + dy, pose[2] + dz, pose[3] + droll]


@pytest.mark.parametrize("pose, grips", [
    (GRASP, True),
    (moved(GRASP, droll=180.0), True),                # a half turn: the same jaw line
    (moved(GRASP, dx=9.9), True), (moved(GRASP, dx=10.1), False),   # xy 10 mm
    (moved(GRASP, dx=-6.0, dy=7.9), True), (moved(GRASP, dx=-6.0, dy=8.1), False),
    (moved(GRASP, droll=9.9), True), (moved(GRASP, droll=-10.1), False),  # roll 10 deg
    (moved(GRASP, dz=4.9), True), (moved(GRASP, dz=5.1), False),   # depth 10 - dz >= 5
    (moved(GRASP, dz=-19.9), True), (moved(GRASP, dz=-20.1), False),  # <= 30
])
def test_a_grasp_inside_and_outside_each_tolerance(pose, grips):
    objects, states, missed = close_at(pose)
    assert (int(states[0]), int(objects[0, 7]), missed) == ((1, 1, 0) if grips else (-1, 0, 1))


def test_a_square_is_grasped_across_either_side():
    # 40 x 40 at yaw 0: roll -72 closes along 90 deg, roll -72 + 90 = 18 along 0 deg
    square = {**BOX, "size_mm": [40.0, 40.0], "yaw_deg": 0.0}
    for roll, grips in ((-72.0, True), (18.0, True), (18.0 - 44.0, False), (-27.0, True)):
        objects, states, missed = close_at([200.0, 500.0, -219.0, roll], objects=[square],
                                           grasp_roll_deg=45.0 if roll == -27.0 else 10.0)
        assert int(states[0]) == (1 if grips else -1), roll


def test_a_grasp_deeper_than_the_object_is_tall_grips_nothing():
    short = {**BOX, "height_mm": 20.0}  # top at -229: a depth of 22 is inside 5 .. 30
    objects, states, missed = close_at([200.0, 500.0, -251.0, 78.0], objects=[short])
    assert (int(states[0]), missed) == (-1, 1)
    objects, states, missed = close_at([200.0, 500.0, -247.0, 78.0], objects=[short])
    assert (int(states[0]), missed) == (1, 0)


def test_a_closing_far_from_every_object_marks_none():
    objects, states, missed = close_at([400.0, 200.0, -219.0, 78.0])
    assert (int(states[0]), missed) == (0, 1)
    # 24 mm from the centre along the long side (inside the 30 mm half length) but past
    # grasp_xy_mm: a failed grasp on it
    along = [24 * math.cos(math.radians(30)), 24 * math.sin(math.radians(30))]
    objects, states, missed = close_at(moved(GRASP, dx=along[0], dy=along[1]))
    assert (int(states[0]), missed) == (-1, 1)


def test_a_held_object_follows_the_tool_and_drops_to_the_table():
    # gripped with the tool 5 mm to +X of the centre, 10 mm below the top, roll 78
    grip = moved(GRASP, dx=5.0)
    # then the tool goes to (100, 600, -150) with roll 48: 30 deg less clockwise, so the
    # box turns 30 deg counterclockwise about the tool: yaw 30 -> 60, its centre offset
    # (-5, 0) -> 5 (-cos 30, -sin 30) = (-4.3301, -2.5); its top stays 10 mm above the tip
    carry = [100.0, 600.0, -150.0, 48.0]
    world = make_block("TableWorld", objects=[BOX])
    out = simulate(world, [(grip, 0.0), (grip, 1.0), (carry, 1.0), (carry, 1.0),
                           (carry, 0.0), (carry, 0.0)])
    held = out[3][0][0]
    assert held == pytest.approx([100 - 4.330127019, 600 - 2.5, -140.0, 40, 60, 30, 60, 1.0])
    assert list(out[3][1]) == [1]
    dropped, states, missed = out[5]
    assert dropped[0] == pytest.approx([100 - 4.330127019, 600 - 2.5, -209.0, 40, 60, 30,
                                        60, 0.0])
    assert list(states) == [2] and missed == 0
    assert out[0][0][0] == pytest.approx([200, 500, -209, 40, 60, 30, 30, 0])  # untouched


def test_an_object_dropped_over_another_lands_on_its_top_face():
    low = {"center_mm": [300.0, 500.0], "size_mm": [60.0, 30.0], "height_mm": 20.0}
    # BOX with yaw 0: x 170 .. 230, top -209; `low` (yaw 0): top -229, picked with roll
    # 18 - 90 = -72 at depth 10 (tip -239), carried at tip -150 (its bottom at -160)
    tall = {**BOX, "yaw_deg": 0.0}
    pick = [300.0, 500.0, -239.0, -72.0]
    for drop_x, z_top in ((259.0, -209.0 + 20.0),  # x 229 .. 289 overlaps 229 .. 230
                          (261.0, -249.0 + 20.0),  # x 231 .. 291: beside it, the table
                          (200.0, -189.0)):
        over = [drop_x, 500.0, -150.0, -72.0]
        world = make_block("TableWorld", objects=[tall, low])
        out = simulate(world, [(pick, 0.0), (pick, 1.0), (over, 1.0), (over, 0.0),
                               (over, 0.0)])
        objects, states, _ = out[-1]
        assert objects[1, :3] == pytest.approx([drop_x, 500.0, z_top])
        assert list(states) == [0, 2]
    # stacked at x = 200, the lower box cannot be gripped (the upper one is): a closing at
    # its grasp pose grips nothing
    below = [200.0, 500.0, -219.0, -72.0]
    out = simulate(world, [(pick, 0.0), (pick, 1.0), (over, 1.0), (over, 0.0),
                           (below, 0.0), (below, 1.0), (below, 1.0)])
    assert list(out[-1][1]) == [-1, 2] and out[-1][2] == 1


def test_world_parameters_are_checked():
    with pytest.raises(GraphError) as info:
        make_block("TableWorld", objects=[{**BOX, "size_mm": [20.0, 30.0]}])
    assert info.value.param == "objects" and "length >= width" in info.value.hint
    with pytest.raises(GraphError) as info:
        make_block("TableWorld", objects=[BOX, {**BOX, "center_mm": [240.0, 520.0]}])
    assert info.value.param == "objects" and "items 0 and 1 overlap" in str(info.value)
    with pytest.raises(GraphError) as info:
        make_block("TableWorld", objects=[{"center_mm": [0, 0], "size_mm": [1, 1]}])
    assert info.value.param == "objects" and "'height_mm' is required" in str(info.value)
    with pytest.raises(GraphError) as info:
        make_block("TableWorld", grasp_depth_mm=[30, 5])
    assert info.value.param == "grasp_depth_mm"


# -- a small run and its report ------------------------------------------------------------
RUN = """
servolink: 1
rate: 0.1
blocks:
  # two commands: to box A's grasp pose and close, then to its place and open
  target: {type: Step, params: {step_time: 3.0, initial: [250, 450, -219, 78],
                                final: [150, 600, -150, 78]}}
  grip: {type: Step, params: {step_time: 3.0, initial: 1, final: 0}}
  seq: {type: Step, params: {step_time: 3.0, initial: 1, final: 2}}
  robot: {type: ScaraPlant}
  world:
    type: TableWorld
    params:
      objects:
        - {center_mm: [250, 450], size_mm: [60, 30], height_mm: 40, yaw_deg: 30}
        - {center_mm: [100, 550], size_mm: [40, 40], height_mm: 20}
  estimates: {type: Constant, params: {value: [[101, 548, -231, -70], [252, 451, -207, 80]]}}
  latch: {type: Step, params: {step_time: 0.5, initial: 0, final: 1}}
  report: {type: PickReport, params: {places_mm: [[50, 600], [150, 600]], csv: CSV}}
links:
  - target.y -> robot.target
  - grip.y -> robot.grip
  - seq.y -> robot.seq
  - robot.pose -> world.pose
  - robot.gripper -> world.gripper
  - estimates.y -> report.poses
  - latch.y -> report.latch
  - world.objects -> report.objects
  - world.states -> report.states
"""


def test_the_report_of_a_small_pick_and_place_run(write_graph, tmp_path, capsys):
    table = tmp_path / "out" / "pick.csv"
    sim = Simulator(compile_file(write_graph(RUN.replace("CSV", str(table)))),
                    log=["robot.done", "world.states"])
    assert sim.run(duration=7.0) == 71
    done = sim.recorded()["robot.done"][1]
    assert done[-1] == 2 and done[29] == 1  # both commands completed, the first by 3 s
    text = capsys.readouterr().out.splitlines()
    # A (object 1) is detection 2: true roll 18 - (30 + 90) = -102 -> 78; carried to
    # (150, 600), one of the two places, and dropped to the table (top -249 + 40). B
    # (object 2, a square at yaw 0: roll 18 - 90 = -72) is detection 1, left where it
    # was: no place is given to an object not released.
    assert text[1].split() == ["1", "2", "250.0", "450.0", "-209.0", "78.0",
                               "252.0", "451.0", "-207.0", "80.0",
                               "+2.0", "+1.0", "+2.0", "+2.0",
                               "150.0", "600.0", "150.0", "600.0", "0.0", "placed"]
    assert text[2].split() == ["2", "1", "100.0", "550.0", "-229.0", "-72.0",
                               "101.0", "548.0", "-231.0", "-70.0",
                               "+1.0", "-2.0", "-2.0", "+2.0",
                               "100.0", "550.0", "-", "-", "-", "not", "picked"]
    assert text[3] == "picked and placed 1 of 2"
    with open(table) as handle:
        rows = list(csv.DictReader(handle))
    assert [r["status"] for r in rows] == ["placed", "not picked"]
    assert [(r["picked"], r["placed"]) for r in rows] == [("1", "1"), ("0", "0")]
    assert float(rows[0]["final_z_top_mm"]) == pytest.approx(-209.0)
    assert float(rows[0]["err_roll_deg"]) == pytest.approx(2.0)
    assert float(rows[0]["place_err_mm"]) == pytest.approx(0.0, abs=1e-9)
    assert math.isnan(float(rows[1]["place_err_mm"]))  # not released: no place given


def test_the_report_folds_rolls_pairs_within_match_mm_and_says_when_nothing_latched(capsys):
    objects = np.array([[180, 520, -209, 40, 60, 30, 0, 0],
                        [300, 450, -229, 20, 40, 20, 45, 0]], float)
    report = make_block("PickReport", places_mm=[[100, 600]])
    # detection 1 is 60 mm from everything (past match_mm 50); detection 2 has roll 108,
    # i.e. -72 folded, the grasp roll of yaw 0: 18 - 90
    estimates = np.array([[360, 450, -229, 63], [181, 519, -210, 108]], float)
    simulate(report, [(estimates, 1.0, objects, np.array([0, 0]))])
    rows = report.rows()
    assert [r["detection"] for r in rows] == [2, 0]
    assert rows[0]["est_roll_deg"] == pytest.approx(-72.0) and rows[0]["err_roll_deg"] == 0
    assert rows[1]["true_roll_deg"] == pytest.approx(63.0)  # 18 - 135 + 180
    assert math.isnan(rows[1]["est_x_mm"]) and rows[1]["status"] == "not picked"
    assert report.summary(rows) == "picked and placed 0 of 2 (1 detection matched no object)"
    report = make_block("PickReport", quiet=True)
    simulate(report, [(estimates, 0.0, objects, np.array([0, 0]))])
    assert report.summary(report.rows()) == "picked and placed 0 of 2 (no estimates latched)"
    report.stop()
    assert capsys.readouterr().out == ""


def test_each_released_object_is_given_the_nearest_free_place():
    # three boxes released (state 2): one 3 mm from place (100, 600), one 4 mm from
    # (180, 600) although it was detected first, one 40 mm from both: by hand, the
    # nearest pairs first give (100, 600) and (180, 600) to the first two; the third has
    # no place left and is off target; a fourth never released gets no place
    start = np.array([[300, 400, -209, 40, 60, 30, 0, 0], [400, 400, -209, 40, 60, 30, 0, 0],
                      [500, 400, -209, 40, 60, 30, 0, 0], [500, 300, -209, 40, 60, 30, 0, 0]],
                     float)
    end = start.copy()
    end[:3, :2] = [[103, 600], [180, 604], [140, 640]]
    report = make_block("PickReport", places_mm=[[100, 600], [180, 600]])
    estimates = start[:, [0, 1, 2, 6]]
    simulate(report, [(estimates, 1.0, start, np.zeros(4)), (estimates, 0.0, end,
                                                              np.array([2, 2, 2, 0]))])
    rows = report.rows()
    assert [r["status"] for r in rows] == ["placed", "placed", "off target", "not picked"]
    assert [(r["target_x_mm"], r["target_y_mm"]) for r in rows[:2]] == [(100, 600), (180, 600)]
    assert [r["place_err_mm"] for r in rows[:2]] == pytest.approx([3.0, 4.0])
    assert math.isnan(rows[2]["target_x_mm"]) and math.isnan(rows[3]["target_x_mm"])
