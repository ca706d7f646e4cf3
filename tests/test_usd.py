"""character.usda in Pixar's USD (`usd-core` from PyPI): the stage opens
with its metadata, every registered validator passes, UsdSkel computes joint
world transforms that are the BVH's forward kinematics (turned Y-up) to
0.1 mm at several time codes, and the skinned mesh's points follow their
joints."""

from __future__ import annotations

import numpy as np
import pytest
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation

from pipelines import UP_TO_Y, Bvh, solve_demo_clip

TIMES = [0, 1, 250, 777]


@pytest.fixture(scope="module", params=["+y", "+z"])
def solved(request, tmp_path_factory):
    out = solve_demo_clip(tmp_path_factory.mktemp("usd"), request.param)
    stage = Usd.Stage.Open(str(out / "character.usda"))
    return request.param, out, Bvh.read(out / "motion.bvh"), stage


def test_stage_metadata(solved):
    _, _, bvh, stage = solved
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    # (the BVH's Frame Time has 9 decimals)
    assert stage.GetTimeCodesPerSecond() == pytest.approx(bvh.fps, rel=1e-6)
    assert stage.GetFramesPerSecond() == stage.GetTimeCodesPerSecond()
    assert stage.GetStartTimeCode() == 0
    assert stage.GetEndTimeCode() == len(bvh.root_pos) - 1
    assert stage.GetDefaultPrim().GetTypeName() == "SkelRoot"


def test_every_validator_passes(solved):
    _, _, _, stage = solved
    registry = UsdValidation.ValidationRegistry()
    validators = registry.GetOrLoadAllValidators()
    assert len(validators) >= 20
    errors = UsdValidation.ValidationContext(validators).Validate(stage)
    text = [f"{e.GetValidator().GetMetadata().name}: {e.GetMessage()}" for e in errors]
    assert text == []


def joint_names(skel):
    return [str(j).split("/")[-1] for j in skel.GetJointsAttr().Get()]


def test_joint_world_transforms_are_the_bvh(solved):
    up, _, bvh, stage = solved
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton"))
    names = joint_names(skel)
    assert [n for n in names if not n.endswith("_end")] == bvh.names
    query = UsdSkel.Cache().GetSkelQuery(skel)
    u = UP_TO_Y[up]
    worst = 0.0
    for t in TIMES:
        xf = query.ComputeJointWorldTransforms(UsdGeom.XformCache(Usd.TimeCode(t)))
        got = {n: np.array(m.ExtractTranslation()) for n, m in zip(names, xf)}
        _, p, ends = bvh.fk(t)
        for j, n in enumerate(bvh.names):
            worst = max(worst, np.linalg.norm(got[n] - u @ p[j]))
            if j in ends:
                worst = max(worst, np.linalg.norm(got[n + "_end"] - u @ ends[j]))
    print(f"USD ({up} up): UsdSkel joint world positions vs the BVH: largest difference {worst * 1e3:.5f} mm")
    assert worst < 1e-4


def test_skinned_points_follow_their_joints(solved):
    up, _, bvh, stage = solved
    skel = UsdSkel.Skeleton(stage.GetPrimAtPath("/Character/Skeleton"))
    cache = UsdSkel.Cache()
    root = UsdSkel.Root(stage.GetPrimAtPath("/Character"))
    cache.Populate(root, Usd.TraverseInstanceProxies())
    query = cache.GetSkelQuery(skel)
    names = joint_names(skel)
    bind = [np.array(m.ExtractTranslation()) for m in skel.GetBindTransformsAttr().Get()]
    u = UP_TO_Y[up]
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    assert [p.GetName() for p in meshes] == ["centre", "left", "right"]
    checked, worst = 0, 0.0
    for prim in meshes:
        sq = cache.GetSkinningQuery(prim)
        assert sq and sq.HasJointInfluences()
        rest = np.array(UsdGeom.Mesh(prim).GetPointsAttr().Get())
        idx = np.array(sq.GetJointIndicesPrimvar().Get()).reshape(-1, 4)
        w = np.array(sq.GetJointWeightsPrimvar().Get()).reshape(-1, 4)
        rigid = 0
        for t in TIMES[1:3]:
            points = UsdGeom.Mesh(prim).GetPointsAttr().Get()
            xforms = query.ComputeSkinningTransforms(Usd.TimeCode(t))
            assert sq.ComputeSkinnedPoints(xforms, points, Usd.TimeCode(t))
            skinned = np.array(points)
            g, p, _ = bvh.fk(t)
            # linear blend skinning of the BVH's bones (a rigid vertex: its bone alone)
            for v in range(0, len(rest), 7):
                want = np.zeros(3)
                for k in range(4):
                    if w[v, k] > 0:
                        j = bvh.names.index(names[idx[v, k]])
                        want += w[v, k] * (p[j] + g[j] @ (rest[v] - bind[idx[v, k]]))
                worst = max(worst, np.linalg.norm(skinned[v] - u @ want))
                checked += 1
                rigid += w[v, 0] == 1.0
        assert rigid > 0
    print(f"USD ({up} up): skinned points vs the BVH's bones: largest difference {worst * 1e3:.5f} mm ({checked} points)")
    assert checked > 200
    assert worst < 1e-4
