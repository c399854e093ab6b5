"""The skinned Anny person: anthropometry, gestures, pointing, ground truth, determinism, no torch at run time."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from sim.body.articulation import HAND_SHAPES, rotation, signed_angle, unit
from sim.body.person import GESTURES, AnnyHuman, BodyParams, phenotype_for_stature, stature
from sim.body.rig import Phenotype, load_rig

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def adults() -> list[AnnyHuman]:
    rng = np.random.default_rng(7)
    return [AnnyHuman(BodyParams.sample(rng)) for _ in range(6)]


def test_sampled_adults_have_adult_proportions(adults):
    for h in adults:
        sk, v = h.skeleton, h.rest.vertices
        assert 1.50 <= h.params.height <= 2.02, h.params.height
        span = np.ptp(v[:, 0])  # Anny's rest pose holds the arms out: the span is at least the stature's 0.6
        assert 0.6 * h.params.height < span < 1.1 * h.params.height
        for s in ("R", "L"):
            palm = np.linalg.norm(sk.head(f"finger2-1.{s}") - sk.head(f"finger5-1.{s}"))
            # palm width: the hand's extent across the knuckles (within 5 mm of the MCP line, thumb left out)
            hand_v = np.unique(h.rig.faces[h._hand_faces[s]])
            dominant = h.rig.dominant_bone[hand_v]
            thumb = np.isin(dominant, [sk.idx[f"finger1-{j}.{s}"] for j in (1, 2, 3)])
            p = v[hand_v[~thumb]] - sk.head(f"finger3-1.{s}")
            long_axis = unit(sk.head(f"finger3-1.{s}") - sk.head(f"wrist.{s}"))
            knuckles = p[np.abs(p @ long_axis) < 0.005]
            width = np.ptp(knuckles @ sk.radial(s))
            assert 0.05 < palm < 0.09 and 0.07 <= width <= 0.10, (palm, width)
            index = np.linalg.norm(v[sk.tip_vertex[s]] - sk.head(f"finger2-1.{s}"))
            assert 0.065 <= index <= 0.09, index


def test_a_requested_stature_is_reached():
    rig = load_rig()
    ph = phenotype_for_stature(rig, Phenotype(gender=0.2), 1.80)
    assert abs(stature(rig, ph) - 1.80) < 1e-6
    with pytest.raises(ValueError, match="out of reach"):
        phenotype_for_stature(rig, Phenotype(), 2.5)
    # a male body cannot be 1.30 m; with the gender free (drawn, not fixed) the least move towards female can
    male = Phenotype(gender=0.0)
    with pytest.raises(ValueError, match="out of reach"):
        phenotype_for_stature(rig, male, 1.30)
    short = phenotype_for_stature(rig, male, 1.30, free_gender=True)
    assert abs(stature(rig, short) - 1.30) < 1e-6 and 0.0 < short.gender <= 1.0
    assert phenotype_for_stature(rig, male, 1.30, free_gender=True) == short  # deterministic
    moved_less = replace(short, gender=short.gender - 1 / 32)
    assert stature(rig, replace(moved_less, height=0.0)) > 1.30 + 1e-4  # one step less would not reach it
    tall = phenotype_for_stature(rig, Phenotype(gender=1.0), 2.40, free_gender=True)
    assert abs(stature(rig, tall) - 2.40) < 1e-6 and tall.gender < 1.0
    assert phenotype_for_stature(rig, male, 1.80, free_gender=True).gender == 0.0  # reachable: gender kept


def _every_midpoint_bisection(statures, metres: float) -> float:
    a, b = 0.0, 1.0
    for _ in range(40):
        m = (a + b) / 2
        a, b = (m, b) if statures(m) < metres else (a, m)
    return (a + b) / 2


def test_the_height_bisection_skips_sure_midpoints_and_gives_the_every_midpoint_result(monkeypatch):
    from sim.body import person

    rig, rng = load_rig(), np.random.default_rng(4)
    for _ in range(12):
        ph = Phenotype(gender=rng.uniform(), muscle=rng.uniform(), weight=rng.uniform(), proportions=rng.uniform())
        lo, hi = stature(rig, replace(ph, height=0.0)), stature(rig, replace(ph, height=1.0))
        for metres in (lo, hi, lo + (hi - lo) * rng.uniform()):
            want = _every_midpoint_bisection(lambda m, ph=ph: stature(rig, replace(ph, height=m)), metres)
            assert person._bisect_height(rig, ph, metres) == want
    calls = []
    monkeypatch.setattr(person, "stature", lambda r, p: calls.append(p.height) or stature(r, p))
    person._bisect_height(rig, Phenotype(), 1.7)
    assert len(calls) < 12  # 40 midpoints, most decided by the line through heights 0 and 1
    # a stature that is not affine in the height: the prediction fails its check, every midpoint is evaluated
    curved = lambda r, p: 1.5 + 0.4 * p.height**3  # noqa: E731
    monkeypatch.setattr(person, "stature", curved)
    assert person._bisect_height(rig, Phenotype(), 1.6) == _every_midpoint_bisection(lambda m: 1.5 + 0.4 * m**3, 1.6)


def test_people_presets_keep_the_train_held_out_split_on_the_new_body():
    """people-train / people-held-out apply their stature, build and skin ranges to the Anny body (the
    'people' preset lets the body draw them): held-out people are shorter, heavier and darker."""
    from sim.body.appearance import nearest_skin_tone
    from sim.body.posing import body_params
    from sim.scene.sampler import HELD_OUT_SKIN, SAMPLER_PRESETS, SamplerConfig, sample_scene

    with pytest.raises(ValueError, match="body_ranges"):
        SamplerConfig(body="anny", body_ranges="sampler")
    for name, lo, hi in (("people-train", 1.6, 1.95), ("people-held-out", 1.45, 1.6)):
        cfg = SAMPLER_PRESETS[name]
        assert cfg.body == "anny" and cfg.look and cfg.body_ranges == "config"
        for i in range(6):
            hs = sample_scene(11, i, cfg).human
            assert hs.body == "anny" and lo <= hs.height <= hi and hs.shirt_color is None
            bp = body_params(sample_scene(11, i, cfg).seed, hs)
            assert abs(bp.height - hs.height) < 1e-3, (bp.height, hs.height)
            assert bp.appearance.skin_tone == nearest_skin_tone(hs.skin_color)
            if name == "people-held-out":
                assert bp.phenotype.weight >= 0.74  # build 1.15-1.3
    held = {nearest_skin_tone(c) for c in HELD_OUT_SKIN}
    assert nearest_skin_tone(sample_scene(11, 0, SAMPLER_PRESETS["people-held-out"]).human.skin_color) in held
    free = sample_scene(11, 0, SAMPLER_PRESETS["people"]).human
    assert free.height is None and free.skin_color is None and free.build is None


def _finger_angles(h: AnnyHuman, pose_L: np.ndarray, side: str, num: int) -> np.ndarray:
    """Posed flexion angles (deg) of a finger's MCP, PIP and DIP, measured from the posed joint positions."""
    rig, sk = h.rig, h.skeleton
    G, heads = rig.forward_kinematics(h.rest, pose_L, np.zeros(3))
    names = [f"metacarpal{num - 1}.{side}"] + [f"finger{num}-{j}.{side}" for j in (1, 2, 3)]
    pts = [heads[sk.idx[b]] for b in names]
    rest = [sk.head(b) for b in names]
    d = names[-1]
    tip_rest = rest[3] + (rest[3] - rest[2]) * 0.8
    pts.append(heads[sk.idx[d]] + G[sk.idx[d]] @ (tip_rest - rest[3]))
    segs = [unit(b - a) for a, b in zip(pts, pts[1:])]
    n = G[sk.idx[f"wrist.{side}"]] @ sk.palm_normal(side)
    axis = unit(np.cross(segs[0], n))  # the finger's flexion axis: across the metacarpal, in the palm's plane
    return np.degrees([signed_angle(segs[j], segs[j + 1], axis) for j in range(3)])


@pytest.mark.parametrize("gesture", ["point", "fist", "relaxed", "open-palm"])
def test_each_gesture_sets_its_finger_joint_angles(adults, gesture):
    h = adults[0]
    shape = HAND_SHAPES[gesture]
    L = h.skeleton.identity()
    h.skeleton.hand_rotations(L, "R", shape)
    for k, num in enumerate((2, 3, 4, 5)):
        measured = _finger_angles(h, L, "R", num)
        want = shape.fingers[k][[0, 2, 3]]
        # MCP spread tilts the measuring plane a little; PIP and DIP are exact
        np.testing.assert_allclose(measured[1:], want[1:], atol=1.0)
        assert abs(measured[0] - want[0]) < 4.0


def test_pointing_aims_the_index_within_half_a_degree(adults):
    rng = np.random.default_rng(3)
    for h in adults:
        for _ in range(4):
            target = np.array([rng.uniform(0.8, 3.0), rng.uniform(-1.5, 1.5), rng.uniform(0.05, 0.4)])
            yaw = math.atan2(target[1], target[0]) + rng.uniform(-0.5, 0.5)
            pose = h.pose(0.0, 0.0, yaw, "point", target=target, rng=rng)
            to_target = unit(target - pose.ray.origin)
            assert math.degrees(math.acos(min(1.0, float(to_target @ pose.ray.direction)))) < 0.5
            tip_mesh = pose.hand_points[np.argmax(pose.hand_points @ pose.ray.direction)]
            assert np.linalg.norm(tip_mesh - pose.ray.origin) < 0.01  # the ray starts at the mesh's fingertip


def test_every_gesture_poses_and_keeps_the_feet_on_the_floor(adults):
    h = adults[1]
    for g in GESTURES:
        pose = h.pose(1.0, 2.0, 0.3, g, target=np.array([2.5, 2.5, 0.1]), rng=np.random.default_rng(0))
        v = np.vstack([m.mesh.vertices for m in pose.meshes])
        assert abs(v[:, 2].min()) < 0.005
        assert {m.instance for m in pose.meshes} == {"hand", "other_hand", "human"}
        for k in ("head", "eye", "shoulder", "elbow", "wrist", "index_tip", "palm_center", "other_wrist"):
            assert np.all(np.isfinite(pose.keypoints[k]))
    wave = h.pose(0, 0, 0, "wave", rng=np.random.default_rng(0))
    assert wave.keypoints["wrist"][2] > wave.keypoints["elbow"][2]


def _pose_bytes(pose) -> bytes:
    parts = [pose.keypoints[k].tobytes() for k in sorted(pose.keypoints)] + [pose.hand_points.tobytes()]
    return b"".join(parts + [np.asarray(m.mesh.vertices).tobytes() + np.asarray(m.mesh.vertex_normals).tobytes() for m in pose.meshes])


def test_a_pose_has_the_same_bytes_from_a_fresh_person_and_after_other_poses():
    """The per-person caches (legs, arms, hand shapes, joint rotations, the upper arm) change no result."""
    params = BodyParams.sample(np.random.default_rng(11))
    target = np.array([1.6, 0.5, 0.1])

    def pose(h: AnnyHuman, gesture: str, x: float, elbow: float):
        return h.pose(
            x,
            0.2,
            0.3,
            gesture,
            target=target,
            wrist_deviation_deg=(4.0, -6.0),
            elbow_flex_deg=elbow,
            rng=np.random.default_rng(5),
            look_at=np.array([2.0, 1.0, 0.35]),
        )

    warm = AnnyHuman(params)
    for gesture, x, elbow in (("point", 0.0, 20.0), ("fist", 0.4, 10.0), ("point-thumb-out", -0.3, 5.0), ("wave", 0.1, 10.0)):
        pose(warm, gesture, x, elbow)
    for gesture in ("point", "open-palm"):
        assert _pose_bytes(pose(warm, gesture, 0.2, 12.0)) == _pose_bytes(pose(AnnyHuman(params), gesture, 0.2, 12.0))


def test_the_arm_chain_from_the_kept_upper_arm_equals_the_full_forward_kinematics(adults):
    rng = np.random.default_rng(2)
    h = adults[0]
    for _ in range(40):
        L = np.stack([rotation(unit(rng.normal(size=3)), rng.uniform(-1, 1)) for _ in h.rig.bone_labels])
        shift = np.array([rng.uniform(-0.05, 0.05), 0.0, 0.0])
        for side in ("R", "L"):
            full, part = h._chain_of(*h.rig.forward_kinematics(h.rest, L, shift), side), h._chain(L, side, shift)
            for field in ("elbow", "wrist", "tip", "direction", "palm_normal", "thumb_side"):
                assert getattr(full, field).tobytes() == getattr(part, field).tobytes()


SCENES = ["close", "mid", "far", "cluttered", "group"]


def _anny_scene(name: str, tmp_path: Path) -> Path:
    import yaml

    data = yaml.safe_load((ROOT / "scenes" / f"{name}.yaml").read_text())
    data["human"]["body"] = "anny"
    out = tmp_path / f"{name}.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


@pytest.mark.parametrize("name", SCENES)
def test_true_ray_passes_within_2cm_of_the_target_in_the_shipped_scenes(make_sim, tmp_path, name):
    from sim.scene.spec import load_scene

    scene = load_scene(_anny_scene(name, tmp_path))
    sim = make_sim(scene)
    if scene.human.target is None:
        pytest.skip("no target")
    ray = sim.human_pose.ray
    v = sim.target_point - ray.origin
    assert np.linalg.norm(v - (v @ ray.direction) * ray.direction) < 0.02 and v @ ray.direction > 0
    f = sim.render()
    assert f.truth.hand_box is not None and f.truth.human_box is not None
    assert (f.mask == 5).sum() > 50  # the gesturing hand is in the mask


def test_same_seed_same_bytes_across_processes_and_no_torch(tmp_path):
    scene = _anny_scene("mid", tmp_path)
    code = (
        "import sys, hashlib; from sim.scene.spec import load_scene; from sim.world.simulation import Simulation\n"
        f"s = Simulation(load_scene({str(scene)!r}), collisions=False); f = s.render(); s.close()\n"
        "print(hashlib.sha256(f.frame.rgb.tobytes() + f.frame.depth.tobytes() + f.mask.tobytes()).hexdigest())\n"
        "print('torch' in sys.modules, 'anny' in sys.modules)\n"
    )
    outs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300) for _ in range(2)]
    for o in outs:
        assert o.returncode == 0, o.stderr
    lines = [o.stdout.split() for o in outs]
    assert lines[0][0] == lines[1][0]
    assert lines[0][1:] == ["False", "False"]


def test_cross3_has_np_cross_bits():
    from sim.body.articulation import cross3

    rng = np.random.default_rng(8)
    for _ in range(2000):
        a, b = rng.normal(size=(2, 3)) * 10.0 ** rng.uniform(-8, 8, size=(2, 1))
        assert cross3(a, b).tobytes() == np.cross(a, b).tobytes()
    assert cross3(np.array([1.0, 0, 0]), np.array([0, 1.0, 0])).tolist() == [0.0, 0.0, 1.0]


def test_the_clothed_rest_mesh_equals_the_one_from_every_vertex_normal():
    from sim.sensor.render import vertex_normals

    for seed in (0, 1, 5):
        h = AnnyHuman(BodyParams.sample(np.random.default_rng(seed)))
        offsets = h.dressed.offsets
        assert 0.2 < (offsets != 0).mean() < 0.8
        want = h.rest.vertices + vertex_normals(h.rest.vertices, h.rig.faces) * offsets[:, None]
        assert h._clothed.vertices.tobytes() == want.tobytes()
