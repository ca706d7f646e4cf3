"""Python writes the pipeline formats as the CLI does: `Motion.write_trc`,
`write_c3d`, `write_osim`, `write_usd` and `write_outputs` with
`export=[...]` give the CLI's bytes for the same C3D trial and options (the
trial's units and markers travel with the Take read from it)."""

from __future__ import annotations

import warnings

import bodycal

from pipelines import ROOT, cli

TRIAL = ROOT / "data/c3d/kineticstoolkit/kinematics_basket_sprint_1300_900.c3d"
TEMPLATE = ROOT / "data/templates/basket_arm.toml"
FILES = ["markers.trc", "markers.c3d", "model.osim", "motion.mot", "character.usda"]


def test_python_writes_the_cli_bytes(tmp_path):
    cli("solve", TRIAL, "--template", TEMPLATE, "--out", tmp_path / "cli", "--export", "trc,c3d,osim,usd",
        "--markers-sensors", "--quiet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", bodycal.BodycalWarning)
        take = bodycal.read_take(TRIAL, template=TEMPLATE)
        motion = bodycal.solve(take, template=TEMPLATE, export=["trc", "c3d", "osim", "usd"], markers_sensors=True)
    written = motion.write_outputs(tmp_path / "py")
    for name in FILES:
        assert str(tmp_path / "py" / name) in written
        assert (tmp_path / "py" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes(), name
    one = tmp_path / "one"
    one.mkdir()
    motion.write_trc(one / "m.trc")
    motion.write_c3d(one / "m.c3d")
    motion.write_osim(one / "m.osim")
    motion.write_usd(one / "c.usda")
    pairs = [("m.trc", "markers.trc"), ("m.c3d", "markers.c3d"), ("m.osim", "model.osim"), ("m.mot", "motion.mot"),
             ("c.usda", "character.usda")]
    for mine, theirs in pairs:
        assert (one / mine).read_bytes() == (tmp_path / "cli" / theirs).read_bytes(), mine
