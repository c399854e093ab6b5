"""The person's hands look like hands: lighter, pinker palms and finger pads, fingernails, joint creases.

Checked on the per-vertex colours of :func:`sim.body.appearance.dress` and on the rendered rest hand seen from
the palm and from the back under even (ambient) light, with numbers measured on the shipped rig.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sim.body.appearance import REGIONS, Appearance, dress, hand_map, palm_colour
from sim.body.rig import Phenotype, load_rig


@pytest.fixture(scope="module")
def rig():
    return load_rig()


@pytest.fixture(scope="module")
def rest(rig):
    return rig.rest(Phenotype(gender=0.3, weight=0.6))


def _hands(rig) -> np.ndarray:
    names = rig.region_names
    return np.isin(rig.face_region, [names.index("hand.L"), names.index("hand.R")])


def _hand_vertices(rig, side: str) -> np.ndarray:
    return np.unique(rig.faces[rig.face_region == rig.region_names.index(f"hand.{side}")])


@pytest.fixture(scope="module")
def hm(rig, rest):
    mask = np.zeros(rig.n_vertices, bool)
    mask[np.unique(rig.faces[_hands(rig)])] = True
    return hand_map(rig, rest, mask)


def _palm_normal(rig, rest, side: str) -> np.ndarray:
    i, H, s = rig.bone_index, rest.heads, 1.0 if side == "R" else -1.0
    n = -s * np.cross(H[i[f"finger3-1.{side}"]] - H[i[f"wrist.{side}"]], H[i[f"finger2-1.{side}"]] - H[i[f"finger5-1.{side}"]])
    return n / np.linalg.norm(n)


def test_palm_side_is_where_the_palm_normal_points(rig, rest, hm):
    """Vertices marked palmar lie on the palm's side of the hand, dorsal ones on the back (by position
    along the palm normal from the hand's mid-plane through the knuckles), on both hands."""
    normals = trimesh.Trimesh(rest.vertices, rig.faces, process=False).vertex_normals
    for side in ("R", "L"):
        v = _hand_vertices(rig, side)
        n = _palm_normal(rig, rest, side)
        palm, back = v[hm.palmar[v] > 0.6], v[hm.palmar[v] < -0.6]
        assert 450 <= len(palm) <= 700 and 250 <= len(back) <= 400, (len(palm), len(back))  # of 1609 (569, 312)
        assert (normals[palm] @ n).mean() > 0.6 and (normals[back] @ n).mean() < -0.6
    assert not hm.palmar[hm.blend == 0].any() and not hm.nail[~hm.hand].any() and not hm.crease[~hm.hand].any()


def test_five_nails_per_hand_on_the_back_of_the_finger_tips(rig, rest, hm):
    for side in ("R", "L"):
        for k in range(1, 6):
            b = rig.bone_index[f"finger{k}-3.{side}"]
            tip = np.flatnonzero(hm.hand & (rig.dominant_bone == b))
            nail = tip[hm.nail[tip] > 0.5]
            assert 8 <= len(nail) <= 0.5 * len(tip), (side, k, len(nail), len(tip))
            assert (hm.palmar[nail] < -0.3).all() and (hm.tip[nail] > 0.3).all()
        v = _hand_vertices(rig, side)
        distal = np.isin(rig.dominant_bone[v], [rig.bone_index[f"finger{k}-3.{side}"] for k in range(1, 6)])
        assert not (hm.nail[v[~distal]] > 0).any()


def _lightness(rgb: np.ndarray) -> np.ndarray:
    return rgb @ np.array([0.299, 0.587, 0.114])


@pytest.mark.parametrize(("tone", "margin"), [(0.5, -0.08), (2.5, 0.06), (4.8, 0.22)])
def test_palms_are_lighter_than_backs_most_on_dark_skin(rig, rest, hm, tone, margin):
    """Per-vertex colour: the palm's mean lightness exceeds the back's by ``margin`` (sRGB 0-1; measured -0.05,
    0.09, 0.29: on the lightest skin the pinker palm is a little darker) and the palm is pinker (red over green
    higher) at every tone."""
    d = dress(rig, rest, Appearance(skin_tone=tone, variation_seed=4))
    palm = d.colors[hm.hand & (hm.palmar > 0.6)]
    back = d.colors[hm.hand & (hm.palmar < -0.6) & (hm.nail < 0.05) & (hm.crease < 0.05)]
    lp, lb = _lightness(palm).mean(), _lightness(back).mean()
    assert lp - lb >= margin, (tone, lp, lb)
    assert (palm[:, 0] / palm[:, 1]).mean() > (back[:, 0] / back[:, 1]).mean()
    assert np.allclose(palm_colour(Appearance(skin_tone=tone)), np.median(palm, axis=0), atol=0.08)


def test_nails_are_lighter_than_the_skin_round_them_and_creases_darker(rig, rest, hm):
    d = dress(rig, rest, Appearance(skin_tone=4.0, variation_seed=9))
    c, L = d.colors, _lightness(d.colors)
    nail = hm.hand & (hm.nail > 0.8)
    assert (d.regions[nail] == REGIONS.index("nail")).all()
    back_tip = hm.hand & (hm.tip > 0.1) & (hm.nail < 0.05) & (hm.palmar < -0.3)
    assert L[nail].mean() > L[back_tip].mean() + 0.3  # measured 0.75 against 0.34
    assert np.all(c[nail][:, 0] > c[nail][:, 2])  # a pink bed under the plate, not white
    # flexion creases on the palm side (measured 0.73 of the skin round them), knuckle lines on the back (0.86)
    for sign, least, ratio in ((1.0, 60, 0.8), (-1.0, 15, 0.92)):
        same_side = hm.hand & (sign * hm.palmar > 0.6) & (hm.nail < 0.05)
        on, off = same_side & (hm.crease > 0.8), same_side & (hm.crease < 0.05) & (hm.tip < 0.1)
        assert on.sum() >= least and L[on].mean() < ratio * L[off].mean(), (sign, on.sum(), L[on].mean(), L[off].mean())


def test_the_hands_look_fades_in_over_the_wrist_without_a_seam(rig, rest, hm):
    """The hands' tint and palm colour blend in over the forearm's last centimetres, and no wrist vertex takes
    the shirt's colour: across the edges between the hand's vertices and the forearm's the colour steps less
    than inside the hand (measured 0.045 against 0.057, sRGB, mean of an edge's largest channel step) and about
    as much as on the body's plain skin (0.025)."""
    assert (hm.blend[hm.hand] > 0.99).mean() > 0.95 and ((hm.blend > 0.05) & (hm.blend < 0.95) & ~hm.hand).sum() >= 40
    d = dress(rig, rest, Appearance(skin_tone=0.5, variation_seed=1, top="shirt", long_sleeves=False))
    e = np.concatenate([rig.faces[:, [0, 1]], rig.faces[:, [1, 2]], rig.faces[:, [2, 0]]])
    step = np.abs(d.colors[e[:, 0]] - d.colors[e[:, 1]]).max(axis=1)
    across = hm.hand[e[:, 0]] != hm.hand[e[:, 1]]
    inside = hm.hand[e[:, 0]] & hm.hand[e[:, 1]]
    skin = (d.regions[e] == REGIONS.index("skin")).all(axis=1) & (hm.blend[e] == 0).all(axis=1)
    assert across.sum() >= 100 and (d.regions[e[across]] == REGIONS.index("skin")).all()
    assert step[across].mean() < step[inside].mean() and step[across].mean() < 2.2 * step[skin].mean(), (
        step[across].mean(),
        step[inside].mean(),
        step[skin].mean(),
    )


def test_the_hand_look_is_a_function_of_the_look_alone(rig, rest):
    look = Appearance(skin_tone=3.3, variation_seed=123)
    a, b = dress(rig, rest, look), dress(rig, rest, look)
    assert a.colors.tobytes() == b.colors.tobytes() and a.regions.tobytes() == b.regions.tobytes()
    other = dress(rig, rest, Appearance(skin_tone=3.3, variation_seed=124))
    assert other.colors.tobytes() != a.colors.tobytes()


def test_rendered_palm_is_lighter_than_the_rendered_back(rig, rest):
    """The rest right hand rendered by the project's renderer under even light from the palm side and from
    the back: the palm's pixels are lighter by a measured margin on dark skin (Fitzpatrick V-VI)."""
    from pointcog.types import Intrinsics
    from sim.sensor.render import Lighting, Renderer
    from sim.world.parts import VisualPart

    look = Appearance(skin_tone=4.6, variation_seed=2)
    d = dress(rig, rest, look)
    faces_of = rig.face_region == rig.region_names.index("hand.R")
    used, inv = np.unique(rig.faces[faces_of], return_inverse=True)
    mesh = trimesh.Trimesh(rest.vertices[used], inv.reshape(-1, 3), process=False)
    part = VisualPart("hand", mesh, (1.0, 1.0, 1.0), "hand", roughness=0.75, vertex_colors=d.colors[used])
    n = _palm_normal(rig, rest, "R")
    centre = rest.vertices[used].mean(axis=0)
    mean = {}
    r = Renderer(Intrinsics.kinect_v1(160, 120), Lighting(ambient=1.0, sun_intensity=0.0))
    try:
        r.add_part("hand", part, 5)
        for name, sign in (("palm", 1.0), ("back", -1.0)):
            z = -sign * n  # the camera's optical axis, looking at the hand
            x = np.cross(z, [0.0, 0.0, 1.0])
            x /= np.linalg.norm(x)
            T = np.eye(4)
            T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, centre - 0.45 * z
            color, _, mask = r.render(T)
            assert (mask == 5).sum() > 400
            mean[name] = _lightness(color[mask == 5].astype(float) / 255.0).mean()
    finally:
        r.close()
    assert mean["palm"] > mean["back"] + 0.12, mean


def test_skin_noise_on_a_subset_equals_the_full_body_noise_there(rest):
    """dress computes its noise only where a colour comes from it: each vertex's value is the full body's."""
    from sim.body.appearance import _noise_at, _smooth_noise

    where = np.random.default_rng(2).uniform(size=len(rest.vertices)) < 0.3
    full = _smooth_noise(rest.vertices, 11, 0.015, 8)
    got = _noise_at(rest.vertices, where, 11, 0.015, 8)
    assert np.array_equal(got[where], full[where]) and not got[~where].any()
    assert np.abs(full).max() > 0.5  # a real noise, not zeros


def test_a_bald_scalp_keeps_the_skin_noise_and_hair_replaces_it(rig, rest):
    hair = dress(rig, rest, Appearance(hair_style="short", variation_seed=3))
    bald = dress(rig, rest, Appearance(hair_style="bald", variation_seed=3))
    scalp = bald.regions == REGIONS.index("scalp")
    assert scalp.sum() > 100
    assert np.ptp(bald.colors[scalp], axis=0).max() > 0.02  # the skin's variation, darkened
    assert np.allclose(hair.colors[scalp].mean(axis=0), Appearance().hair_color, atol=0.02)
