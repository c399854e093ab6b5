"""pointcog.target: Algorithm 1 cones and scores, the baselines, degenerate inputs, rendered frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pointcog import objects, target
from pointcog.target import TargetConfig
from pointcog.types import Ray


class Blob:
    """A candidate: a tight cluster of points (1 cm) around a centre."""

    def __init__(self, centre, n: int = 50, radius: float = 0.01, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.points = np.asarray(centre, float) + rng.uniform(-radius, radius, size=(n, 3))
        self.centroid = self.points.mean(axis=0)


RAY = Ray(np.zeros(3), np.array([0.0, 0.0, 1.0]))


def at(angle_deg: float, dist: float, seed: int = 0) -> Blob:
    """A blob ``dist`` from the origin, ``angle_deg`` off the +z ray (in the x-z plane)."""
    a = math.radians(angle_deg)
    return Blob([dist * math.sin(a), 0.0, dist * math.cos(a)], seed=seed)


def pick(cands, method: str = "thesis", **kw) -> target.TargetSelection:
    return target.run(RAY, cands, config=TargetConfig(method=method), **kw)


def test_object_on_the_ray_is_selected() -> None:
    sel = pick([at(25.0, 1.5), at(0.0, 2.0), at(-50.0, 1.0)])
    assert sel.found and sel.index == 1 and sel.cone == "alpha1" and sel.method == "thesis"
    assert len(sel.scores) == 3 and sel.scores[1] < 1e-6 and math.isinf(sel.scores[2])
    assert sel.ms > 0


def test_cones_widen_only_when_alpha1_is_empty() -> None:
    off20, on5, off40 = at(20.0, 2.0), at(5.0, 2.5, seed=1), at(40.0, 1.5, seed=2)
    sel = pick([off20, on5, off40])
    assert sel.index == 1 and sel.cone == "alpha1"
    sel = pick([off20, off40])
    assert sel.found and sel.index == 0 and sel.cone == "alpha2"
    sel = pick([off40])
    assert not sel.found and sel.index is None and "30" in sel.reason
    # alpha2 can be narrowed: then 20 deg is outside too
    assert not target.run(RAY, [off20], config=TargetConfig(alpha1_deg=10, alpha2_deg=18)).found


def test_one_point_inside_the_cone_is_enough() -> None:
    # Centroid 20 deg off, but a tail of points reaches 10 deg: the object is in the alpha1 set.
    body = at(20.0, 2.0).points
    tail = np.array([[2.0 * math.sin(math.radians(10)), 0.0, 2.0 * math.cos(math.radians(10))]])
    obj = Blob([0, 0, 0])
    obj.points = np.vstack([body, tail])
    sel = pick([obj, at(25.0, 1.0, seed=3)])
    assert sel.cone == "alpha1" and sel.index == 0


def test_thesis_prefers_the_object_in_the_way_over_a_near_one_off_to_the_side() -> None:
    # Figure 3.3: a bottle near the hand with a small angle from the tip (8 deg) but a large
    # theta1 - theta2 parallax, and the target further along (10 deg). The angle baseline
    # takes the bottle; Eq. 3.1 takes the target.
    bottle, goal = at(8.0, 0.35), at(10.0, 2.5, seed=4)
    sel = pick([bottle, goal])
    assert sel.found and sel.index == 1 and sel.cone == "alpha1"
    th1, th2 = sel.theta1_deg, sel.theta2_deg
    assert abs(th1[0] - th2[0]) > 5 * abs(th1[1] - th2[1])
    assert pick([bottle, goal], "angle").index == 0


def test_p1_p2_are_used_when_given() -> None:
    bottle, goal = at(8.0, 0.35), at(10.0, 2.5, seed=4)
    # p2 10 cm behind the tip instead of the default 5 cm: the same choice, larger parallax.
    sel = pick([bottle, goal], p1=np.zeros(3), p2=np.array([0.0, 0.0, -0.1]))
    base = pick([bottle, goal])
    assert sel.index == 1 and sel.theta2_deg[0] < base.theta2_deg[0]
    # NaN hand points fall back to the defaults
    assert pick([bottle, goal], p1=np.full(3, np.nan), p2=None).index == 1


def test_baselines_as_defined() -> None:
    near_small_offset = Blob([0.1, 0.0, 0.5])  # angle 11.3 deg, orthogonal distance 0.10
    far_small_angle = Blob([0.2, 0.0, 3.0], seed=5)  # angle 3.8 deg, orthogonal distance 0.20
    behind = Blob([0.0, 0.01, -1.0], seed=6)  # on the line, but behind the hand
    cands = [near_small_offset, far_small_angle, behind]
    a = pick(cands, "angle")
    d = pick(cands, "distance")
    assert a.found and a.index == 1 and a.cone is None
    assert d.found and d.index == 0
    assert math.isclose(d.scores[0], 0.1, abs_tol=0.02) and math.isinf(d.scores[2])
    assert math.isclose(math.degrees(a.scores[1]), 3.8, abs_tol=0.5)
    assert not pick([behind], "distance").found and not pick([behind], "angle").found


@pytest.mark.parametrize("method", target.METHODS)
def test_degenerate_inputs(method: str) -> None:
    assert not pick([], method).found
    empty = Blob([0, 0, 1])
    empty.points = np.zeros((0, 3))
    nan = Blob([0, 0, 1])
    nan.points = np.full((5, 3), np.nan)
    sel = pick([empty, nan], method)
    assert not sel.found and sel.reason
    # behind the hand only
    sel = pick([Blob([0.0, 0.0, -1.0]), Blob([0.3, 0.0, -2.0])], method)
    assert not sel.found and sel.reason
    # empty candidates beside a real one never win
    sel = pick([empty, at(0.0, 2.0), nan], method)
    assert sel.found and sel.index == 1


def test_ray_parallel_to_the_floor_or_up_finds_nothing() -> None:
    # Camera frame, y down: floor objects 0.3 m tall around 1.2 m ahead, hand 1.2 m above the floor.
    floor_y = 1.2
    cands = [Blob([x, floor_y - 0.15, z], seed=i) for i, (x, z) in enumerate([(0.0, 1.2), (0.4, 1.5), (-0.3, 1.0)])]
    parallel = Ray(np.zeros(3), np.array([0.0, 0.0, 1.0]))
    up = Ray(np.zeros(3), np.array([0.0, -1.0, 0.2]))
    for ray in (parallel, up):
        sel = target.run(ray, cands)
        assert not sel.found and sel.index is None and "deg" in sel.reason
    assert target.run(Ray(np.zeros(3), np.array([0.0, 1.0, 1.0])), cands).found  # aimed down at them


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        TargetConfig(method="nearest")
    with pytest.raises(ValueError):
        TargetConfig(alpha1_deg=40, alpha2_deg=30)


# --------------------------------------------------------------------------- rendered frames


@pytest.fixture(scope="module", params=["demo.yaml", "cluttered.yaml"])
def rendered(request):
    from sim.scene.spec import load_scene
    from sim.world.simulation import Simulation
    from tests.conftest import SCENES

    with Simulation(load_scene(SCENES / request.param)) as sim:
        yield sim.render()


def test_rendered_true_ray_selects_the_target(rendered) -> None:
    f = rendered
    t = f.truth
    res = objects.run(f.frame, objects.ObjectsConfig(), (t.human_box, t.hand_box))
    assert res.found, res.reason
    sel = target.run(t.ray_camera, res.candidates)
    assert sel.found, sel.reason
    chosen = res.candidates[sel.index]
    ids = f.mask[chosen.pixels[:, 1], chosen.pixels[:, 0]]
    assert np.mean(ids == t.object(t.target_id).instance_id) > 0.5


def test_ray_likelihood_prefers_the_object_on_the_ray_and_the_first_one_along_it() -> None:
    # on the ray at 2 m beats 12 deg off at 1.5 m (0.31 m lateral, 2.2 sigma)
    sel = pick([at(12.0, 1.5), at(0.0, 2.0)], "ray-likelihood")
    assert sel.found and sel.index == 1
    # two objects both on the ray: the nearer one (its sigma is smaller) wins
    sel = pick([at(0.0, 3.0), at(0.0, 1.2)], "ray-likelihood")
    assert sel.index == 1
    # the tolerance grows with range (default beta 2 deg): 0.3 m off the ray is 4.4 sigma at 0.5 m (sigma
    # 0.067 m) but only 1.9 sigma at 3 m (sigma 0.155 m), so the far object wins; at 0.05 m off, the near one does
    assert pick([Blob([0.3, 0.0, 0.5]), Blob([0.3, 0.0, 3.0])], "ray-likelihood").index == 1
    assert pick([Blob([0.05, 0.0, 0.5]), Blob([0.05, 0.0, 3.0])], "ray-likelihood").index == 0
    # exact figures: the score is the best point's -log-likelihood
    one = Blob([0.0, 0.0, 1.0], n=1, radius=0.0)
    sel = pick([one], "ray-likelihood")
    sigma = 0.05 + 1.0 * math.tan(math.radians(TargetConfig().beta_deg))
    assert sel.scores[0] == pytest.approx(math.log(sigma))


def test_ray_likelihood_ignores_objects_behind_the_hand() -> None:
    sel = pick([Blob([0.0, 0.0, -1.0]), Blob([0.0, 0.0, -2.0])], "ray-likelihood")
    assert not sel.found and "behind" in sel.reason
    with pytest.raises(ValueError):
        TargetConfig(method="ray-likelihood", sigma0=0.0)


def test_ray_likelihood_says_nothing_when_no_object_is_near_the_ray() -> None:
    """The likeliest object 1.2 m off the ray (40 deg at 1.8 m: the can in front of a hidden ball, a wall
    fragment) is no answer; 0.9 m off it still is one; the gate names the distance and can be turned off."""
    far_off = Blob([1.2, 0.0, 1.5])
    sel = pick([far_off], "ray-likelihood")
    assert not sel.found and "1.19 m off" in sel.reason and "1 m" in sel.reason  # the blob's nearest point
    assert pick([Blob([0.9, 0.0, 3.0])], "ray-likelihood").found
    loose = target.run(RAY, [far_off], config=TargetConfig(method="ray-likelihood", max_lateral_m=None))
    assert loose.found and loose.index == 0
    with pytest.raises(ValueError):
        TargetConfig(method="ray-likelihood", max_lateral_m=0.0)


# --------------------------------------------------------------------------- where the ray meets the floor
FLOOR = np.array([0.0, -1.0, 0.0, 0.5])  # camera frame (y down): the floor 0.5 m below the camera, normal up
HAND = np.array([0.0, -0.5, 2.0])  # 1 m above the floor, 2 m ahead
SPOT = np.array([0.4, 0.5, 3.0])  # on the floor
FLOOR_RAY = Ray(HAND, (SPOT - HAND) / np.linalg.norm(SPOT - HAND))
RAY_LIKELIHOOD = TargetConfig(method="ray-likelihood")


def _k():
    from pointcog.types import Intrinsics

    return Intrinsics(fx=500.0, fy=500.0, cx=319.5, cy=239.5, width=640, height=480)


def test_floor_spot_is_where_the_ray_meets_the_plane() -> None:
    assert target.floor_spot(FLOOR_RAY, FLOOR) == pytest.approx(SPOT, abs=1e-9)
    assert target.floor_spot(Ray(HAND, np.array([0.0, -0.6, 0.8])), FLOOR) is None  # pointing up
    assert target.floor_spot(FLOOR_RAY, None) is None
    assert target.floor_spot(FLOOR_RAY, FLOOR, max_range_m=1.0) is None  # 1.50 m along it


def test_a_choice_the_ray_passes_by_to_floor_in_view_is_no_answer() -> None:
    """The ray lands on floor the camera sees; an object 0.5 m beside that is not what was pointed at (the
    trash can in front of a hidden ball); one on the ray is; without depth there, nothing can be said."""
    depth = np.full((480, 640), 3.0, np.float32)
    view = target.FloorView(FLOOR, depth, _k())
    on_ray, beside = Blob(SPOT + [0.0, -0.05, 0.0]), Blob(SPOT + [-0.5, -0.05, 0.0])
    assert target.landing_spot(FLOOR_RAY, view) == pytest.approx(SPOT, abs=1e-9)
    assert target.run(FLOOR_RAY, [on_ray], config=RAY_LIKELIHOOD, floor=view).found
    checked = target.run(FLOOR_RAY, [beside], config=RAY_LIKELIHOOD, floor=view)
    problem = checked.reason
    # |SPOT - HAND| = |(0.4, 1, 1)| = 1.47 m; the blob's centre is 0.47 m off the ray, its nearest point 0.46 m
    assert "meets the floor in view 1.47 m from the hand" in problem and "0.46 m off it" in problem
    assert not checked.found and checked.index is None and checked.ms > 0 and len(checked.scores) == 1
    no_depth = target.FloorView(FLOOR, np.full_like(depth, np.nan), _k())
    assert target.landing_spot(FLOOR_RAY, no_depth) is None
    assert target.run(FLOOR_RAY, [beside], config=RAY_LIKELIHOOD, floor=no_depth).found
    for loose in (0.6, None):
        assert target.run(FLOOR_RAY, [beside], config=TargetConfig(method="ray-likelihood", spot_lateral_m=loose), floor=view).found
    sel = target.run(FLOOR_RAY, [beside], config=RAY_LIKELIHOOD)  # without the floor: no verdict on the spot
    assert sel.found
    thesis = TargetConfig(method="thesis")  # the thesis's method is left as the thesis had it
    with_floor = target.run(FLOOR_RAY, [beside], config=thesis, floor=view)
    assert with_floor.found == target.run(FLOOR_RAY, [beside], config=thesis).found
    assert with_floor.index == target.run(FLOOR_RAY, [beside], config=thesis).index
    with pytest.raises(ValueError, match="spot_lateral_m"):
        TargetConfig(method="ray-likelihood", spot_lateral_m=0.0)


HIDDEN_BALL = """seed: 1009
robot: {x: 0.0, y: 0.0, yaw_deg: -10.5, camera_pitch_deg: -10.0}
human: {x: 2.89, y: -1.71, gesture: point, target: ball}
objects:
  - {id: can, class: trash_can, x: 2.34, y: -0.43, yaw_deg: 221}
  - {id: ball, class: ball, x: 2.93, y: -0.54, scale: 0.8}
"""


def test_the_robot_says_no_target_for_a_ball_hidden_behind_a_trash_can() -> None:
    """Issue 21's case: the pointed ball is out of sight behind the can, which was chosen and learned as
    "ball". The ray lands on floor in view beside the can: the pipeline now answers none, and says why."""
    from pointcog.pipeline import Pipeline
    from sim.scene.spec import loads_scene
    from sim.world.simulation import Simulation

    with Simulation(loads_scene(HIDDEN_BALL)) as sim:
        f = sim.render()
    assert f.truth.object("ball").visible_pixels == 0
    per = Pipeline().perceive(f.frame, f.truth.hand_box, f.truth.human_box)
    assert per.direction is not None and per.direction.found
    assert per.target_object is None and per.stopped_at == "target"
    assert "not among the objects seen" in per.reason


def test_a_ray_passing_over_an_object_to_a_hidden_spot_behind_it_is_no_answer() -> None:
    """The spot where the ray meets the floor is in the image, but the camera sees something 0.5 m nearer there
    (the trash can); the likeliest object lies wholly before the spot, 0.2 m below the ray: the ray passes over it
    to a ball hidden behind it. An object the ray meets, or one that reaches back to the spot, is still chosen."""
    depth = np.full((480, 640), 3.0, np.float32)
    k = _k()
    u, v = int(round(k.fx * SPOT[0] / SPOT[2] + k.cx)), int(round(k.fy * SPOT[1] / SPOT[2] + k.cy))
    depth[v - 3 : v + 4, u - 3 : u + 4] = 2.5
    view = target.FloorView(FLOOR, depth, k)
    land = target.landing(FLOOR_RAY, view)
    assert land is not None and land.hidden and land.seen_depth == pytest.approx(2.5)
    s = (2.6 - HAND[2]) / FLOOR_RAY.direction[2]  # the ray's point 2.6 m deep
    on_ray = FLOOR_RAY.origin + s * FLOOR_RAY.direction
    down = np.array([0.0, 1.0, 0.0]) - FLOOR_RAY.direction[1] * FLOOR_RAY.direction  # camera y is down
    under = Blob(on_ray + 0.25 * down / np.linalg.norm(down))  # 0.25 m below the ray, square to it
    far = float(under.points[:, 2].max())
    sel = target.run(FLOOR_RAY, [under], config=RAY_LIKELIHOOD, floor=view)
    assert not sel.found and "passes 0.2" in sel.reason and "m over the likeliest object" in sel.reason
    assert f"3.00 m deep, behind it (its far side {far:.2f} m deep), where the camera sees 2.50 m" in sel.reason
    assert 2.4 < far < 2.5
    assert target.run(FLOOR_RAY, [Blob(on_ray)], config=RAY_LIKELIHOOD, floor=view).found  # on the ray
    reaching = Blob(on_ray + 0.25 * down / np.linalg.norm(down))
    reaching.points = np.concatenate([under.points, under.points + [0.0, 0.1, 0.45]])  # back to 2.9 m deep
    w = reaching.points - FLOOR_RAY.origin
    assert np.linalg.norm(w - np.outer(w @ FLOOR_RAY.direction, FLOOR_RAY.direction), axis=1).min() > RAY_LIKELIHOOD.hidden_lateral_m
    assert target.run(FLOOR_RAY, [reaching], config=RAY_LIKELIHOOD, floor=view).found  # the spot may be its own
    seen_floor = target.FloorView(FLOOR, np.full((480, 640), 3.0, np.float32), k)  # the spot itself in view
    assert not target.landing(FLOOR_RAY, seen_floor).hidden
    assert target.run(FLOOR_RAY, [under], config=RAY_LIKELIHOOD, floor=seen_floor).found
    off = TargetConfig(method="ray-likelihood", hidden_lateral_m=None)
    assert target.run(FLOOR_RAY, [under], config=off, floor=view).found
    with pytest.raises(ValueError, match="hidden_lateral_m"):
        TargetConfig(method="ray-likelihood", hidden_lateral_m=-1.0)
