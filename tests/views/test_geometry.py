"""The recorded geometry (exudyn_model.geometry) against the plant's own outputs and an
independent Exudyn read, and the pure frame arithmetic of orchestrator.views.animate."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from exudyn_model.component import ExudynCrane
from exudyn_model.configs import rig
from exudyn_model.geometry import COLUMNS, GeometryReader
from exudyn_model.kinematics import crane_attitude, ship_attitude, swing_angles
from exudyn_model.params import override
from orchestrator.views.animate import frame_data, frame_times, sample_at, tension_fraction
from orchestrator.views.geometry import Geometry, GeometryError, load_geometry

SHIP = {"roll": 0.05, "pitch": -0.03, "heave": 0.2}


def _crane(suspension: str, payload: str, steps: int = 0, slew: float = 0.0) -> ExudynCrane:
    crane = ExudynCrane(override(rig(suspension, payload), {"geometry.slew": slew}))
    crane.set_inputs(SHIP)
    crane.setup(0.0, {"theta1_0": 0.04, "theta2_0": 0.09, "psi2_0": -0.05, "tension_0": 25.0})
    for k in range(steps):
        crane.set_inputs({"tension_cmd_1": 40.0, "tension_cmd_2": 20.0})
        crane.do_step(k * 0.01, 0.01)
    return crane


def _read(crane: ExudynCrane) -> dict[str, np.ndarray]:
    values = dict(zip(COLUMNS, GeometryReader(crane).read(), strict=True))
    names = {c[:-2] for c in COLUMNS}
    return {n: np.array([values[f"{n}_{c}"] for c in "xyz"]) for n in names}


def test_jib_and_ship_at_t0_are_the_ship_pose_applied_to_the_crane_frame_points():
    """At set-up the structure stands at the ship's input pose: every jib point is
    O2 + Rx(roll) Ry(pitch) Rz(slew) p with O2 = [0, 0, heave] + Rx Ry base_offset, computed
    here with the numpy kinematics (the build-time form), O1 = [0, 0, heave]; the crane slewed
    0.4 rad, so the ship's axes are not the crane's."""
    crane = _crane("aspd", "sbp", slew=0.4)
    g = crane.params.geometry
    pts = _read(crane)
    att = crane_attitude(SHIP["roll"], SHIP["pitch"], g.slew)
    ship = ship_attitude(SHIP["roll"], SHIP["pitch"])
    o2 = ship @ np.array(g.base_offset) + [0.0, 0.0, SHIP["heave"]]
    np.testing.assert_allclose(pts["O1"], [0.0, 0.0, SHIP["heave"]], atol=1e-12)
    np.testing.assert_allclose(pts["O2"], o2, atol=1e-12)
    for name, local in g.points().items():
        if name in pts:
            np.testing.assert_allclose(pts[name], o2 + att @ local, atol=1e-12, err_msg=name)
    np.testing.assert_allclose(pts["ship_e1"], ship[:, 0], atol=1e-12)
    np.testing.assert_allclose(pts["ship_e2"], ship[:, 1], atol=1e-12)
    crane.terminate()


def test_aspd_and_beam_agree_with_the_plant_outputs_and_exudyn_node_outputs():
    """After 30 steps of a swinging ASPD + beam on a rolling ship: the rope D -> pin is the
    hoist length, the pin and the beam's midpoint are the outputs hook_* and beam_* (crane
    frame), the beam's direction gives theta2, psi2, it is 2 L2 long, and the tagline
    attachments are where Exudyn's own node position and rotation put the body points."""
    import exudyn as exu

    crane = _crane("aspd", "sbp", steps=30)
    out = crane.get_outputs()
    pts = _read(crane)
    o2, att = (np.array(x) for x in crane.structure_pose)
    rope = pts["hoist_end"] - pts["D"]
    assert np.linalg.norm(rope) == pytest.approx(out["hoist_length"], rel=1e-12)
    np.testing.assert_allclose(
        att.T @ (pts["hoist_end"] - o2), [out[f"hook_{c}"] for c in "xyz"], atol=1e-12
    )
    mid = 0.5 * (pts["beam_top"] + pts["beam_bottom"])
    np.testing.assert_allclose(att.T @ (mid - o2), [out[f"beam_{c}"] for c in "xyz"], atol=1e-12)
    axis = pts["beam_bottom"] - pts["beam_top"]
    assert np.linalg.norm(axis) == pytest.approx(crane.params.payload.length, rel=1e-12)
    theta2, psi2 = swing_angles(att.T @ axis)
    assert (theta2, psi2) == pytest.approx((out["theta2"], out["psi2"]), abs=1e-12)
    assert abs(out["theta2"]) > 0.01  # it does swing: the check is not of a trivial pose
    ov = exu.OutputVariableType
    node = crane.handles.hook_node
    centre = crane.mbs.GetNodeOutput(node, ov.Position)
    rot = crane.mbs.GetNodeOutput(node, ov.RotationMatrix).reshape(3, 3)
    h = crane.params.hook
    w, z = h.platform_half_width, h.platform_half_width - h.tagline_drop
    for j, local in enumerate(([w, 0, z], [0, w, z], [0, -w, z], [-w, 0, z]), 1):
        np.testing.assert_allclose(pts[f"attach_{j}"], centre + rot @ local, atol=1e-12)
    np.testing.assert_allclose(pts["aspd"], centre, atol=1e-12)
    np.testing.assert_allclose(
        np.column_stack([pts[f"aspd_e{k}"] for k in (1, 2, 3)]), rot, atol=1e-12
    )
    crane.terminate()


def test_hook_taglines_meet_at_the_hook_and_there_is_no_beam():
    crane = _crane("hook", "regular", steps=5)
    pts = _read(crane)
    for j in range(1, 5):
        np.testing.assert_array_equal(pts[f"attach_{j}"], pts["hoist_end"])
    assert np.isnan(pts["beam_top"]).all() and np.isnan(pts["beam_bottom"]).all()
    crane.terminate()


def test_reading_the_geometry_changes_no_bit_of_the_plant():
    """Two identical plants, one read after every step: the same outputs to the last bit."""
    a, b = _crane("aspd", "sbp"), _crane("aspd", "sbp")
    reader = GeometryReader(b)
    for k in range(40):
        for crane in (a, b):
            crane.set_inputs({"tension_cmd_1": 40.0, "tension_cmd_3": 15.0})
            crane.do_step(k * 0.01, 0.01)
        reader.read()
    assert a.get_outputs() == b.get_outputs()
    a.terminate()
    b.terminate()


# ---- the pure frame arithmetic ---------------------------------------------------------


def test_frame_times_cover_the_span_at_the_frame_rate():
    np.testing.assert_allclose(frame_times(0.0, 2.0, 10.0, 1.0), np.arange(21) * 0.1)
    assert len(frame_times(0.0, 2.0, 10.0, 2.0)) == 11  # 2 s of sim per video second
    assert len(frame_times(1.0, 1.05, 10.0, 1.0)) == 1


def test_sample_at_is_the_nearest_sample():
    t = np.array([0.0, 0.01, 0.02, 0.03])
    assert [sample_at(t, x) for x in (-1.0, 0.004, 0.006, 0.015, 0.029, 5.0)] == [0, 0, 1, 1, 3, 3]


def test_tension_fraction_places_each_tension_in_its_own_band():
    bands = [[15.0, 45.0], [13.0, 37.0], None, [15.0, 45.0]]
    f = tension_fraction(np.array([15.0, 25.0, 30.0, 52.5]), bands)
    assert f[0] == 0.0 and f[1] == 0.5 and math.isnan(f[2]) and f[3] == 1.25


def _geometry(n: int = 3) -> Geometry:
    """A synthetic record: every point and axis column 0 except what each test sets."""
    time_s = np.arange(n) * 0.5
    data = {c: np.zeros(n) for c in COLUMNS}
    data.update({a: np.zeros(n) for a in ("theta1", "psi1", "theta2", "psi2")})
    data.update({f"tension_{j}": np.full(n, 30.0) for j in range(1, 5)})
    for c in "xyz":  # ship axes: identity
        data[f"ship_e1_{c}"] = np.full(n, 1.0 if c == "x" else 0.0)
        data[f"ship_e2_{c}"] = np.full(n, 1.0 if c == "y" else 0.0)
    data["D_x"] = np.full(n, 2.0)
    data["F_x"] = np.full(n, 2.0)
    data["hoist_end_z"] = -1.0 - time_s  # the hook goes down 0.5 m per sample
    data["attach_1_z"] = data["hoist_end_z"]
    data["theta1"] = np.radians([1.0, 2.0, 3.0][:n])
    data["time"] = time_s
    meta = {
        "suspension": "hook",
        "payload": "regular",
        "taglines_attached": True,
        "tension_bands_N": [[15.0, 45.0]] * 4,
    }
    return Geometry(folder=None, name="synthetic", time=time_s, data=data, meta=meta)


def test_frame_data_holds_the_nearest_samples_points():
    frame = frame_data(_geometry(), 0.6)  # nearest sample: t = 0.5
    assert frame["time"] == 0.5 and frame["index"] == 1
    np.testing.assert_array_equal(frame["hoist"], [[2.0, 0.0, 0.0], [0.0, 0.0, -1.5]])
    np.testing.assert_array_equal(frame["taglines"][0], [[2.0, 0.0, 0.0], [0.0, 0.0, -1.5]])
    assert frame["angles_deg"][0] == pytest.approx(2.0)
    assert frame["fraction"] == pytest.approx([0.5] * 4)
    assert frame["aspd"] is None and frame["beam"] is None
    # deck: from -0.15 R to 1.05 R along the ship's x (R = 2 m, the reach of D and F)
    assert frame["deck"][:, 0].min() == pytest.approx(-0.3)
    assert frame["deck"][:, 0].max() == pytest.approx(2.1)


def test_load_geometry_refuses_a_folder_without_geometry_with_how_to_record_it(tmp_path):
    with pytest.raises(GeometryError, match="no such results folder"):
        load_geometry(tmp_path / "nowhere")
    (tmp_path / "manifest.json").write_text(json.dumps({"geometry": None}))
    with pytest.raises(GeometryError) as info:
        load_geometry(tmp_path)
    message = str(info.value)
    assert "\n" not in message and "mtaps run SCENARIO --out DIR --record-geometry" in message
