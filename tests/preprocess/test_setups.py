"""Setups of one, two or more F/T sensors: y is their sum moved to r (docs/MATH.md (16))."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from phri_analysis.config import TrialConfig, paper_setup
from phri_analysis.errors import MissingStreamError, PreprocessError
from phri_analysis.preprocess import preprocess, preprocess_human_force
from phri_analysis.recording import WRENCH_COLUMNS, Stream
from tests.preprocess._synth import synthetic_trial


def _at(t_new: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
    return np.stack([np.interp(t_new, t, x[:, i]) for i in range(x.shape[1])], axis=1)


def _in_sensor(u_r: np.ndarray, q_r_s_xyzw: list[float], p_r_s: list[float]) -> np.ndarray:
    """The wrench in s about s's origin that is ``u_r`` in r, written out (not frames.py)."""
    R = Rotation.from_quat(q_r_s_xyzw).as_matrix()
    f_r, tau_r = u_r[:, :3], u_r[:, 3:]
    lever = np.asarray(p_r_s)
    tau_about_s = tau_r - np.stack(
        [
            lever[1] * f_r[:, 2] - lever[2] * f_r[:, 1],
            lever[2] * f_r[:, 0] - lever[0] * f_r[:, 2],
            lever[0] * f_r[:, 1] - lever[1] * f_r[:, 0],
        ],
        axis=1,
    )
    return np.hstack([f_r @ R, tau_about_s @ R])


def _sensor_stream(ref: Stream, values: np.ndarray, name: str) -> Stream:
    return Stream(ref.stamp_ns, values, "wrench", WRENCH_COLUMNS, source=f"synth:/{name}")


MOUNTS = {
    "ft_wrist": ([0.0, 0.0, 0.04], list(Rotation.from_euler("z", 45, degrees=True).as_quat())),
    "ft_a": ([0.1, -0.05, 0.02], list(Rotation.from_euler("xyz", [0.3, -0.2, 1.1]).as_quat())),
    "ft_b": ([0.6, 0.2, -0.03], list(Rotation.from_euler("zyx", [2.0, 0.4, -0.7]).as_quat())),
    "ft_c": ([-0.2, 0.0, 0.1], list(Rotation.from_euler("y", 90, degrees=True).as_quat())),
}


def _config(signs: dict[str, int]) -> TrialConfig:
    return TrialConfig.from_mapping(
        {
            "ft_sensors": {
                n: {
                    "topic": f"/{n}",
                    "sign": s,
                    "p_r_s_m": MOUNTS[n][0],
                    "q_r_s_xyzw": MOUNTS[n][1],
                }
                for n, s in signs.items()
            }
        }
    )


@pytest.fixture(scope="module")
def clean():
    return synthetic_trial(np.random.default_rng(21), duration_s=3.0, noise=False)


def test_one_wrist_sensor_gives_the_total_wrench(clean) -> None:
    rec, tr = clean
    cfg = _config({"ft_wrist": -1})  # reports the reaction: sign -1
    w = -_in_sensor(tr.y, MOUNTS["ft_wrist"][1], MOUNTS["ft_wrist"][0])
    one = rec.with_streams(ft_wrist=_sensor_stream(rec["ft_robot"], w, "ft_wrist"))
    one = type(one)({k: v for k, v in one.streams.items() if k not in ("ft_robot", "ft_human")})
    sig = preprocess(one, cfg, clock_offset_s=0.0)
    core = slice(300, -300)
    y = _at(sig.t_s, tr.t_s, tr.y)
    assert np.max(np.abs(sig.y[core] - y[core])) < 2e-3 * np.max(np.abs(y))
    np.testing.assert_array_equal(sig.u_human_r, 0.0)  # no human sensor in this setup
    assert np.all(np.isnan(sig.f_human_w))
    assert np.all(np.isnan(sig.f_human_sensor))
    assert any("one-sensor setup (ft_wrist)" in n for n in sig.log.notes)


def test_three_sensors_sum(clean) -> None:
    rec, tr = clean
    t = tr.t_s[:, None]
    share_a = 0.2 * tr.y + 0.3 * np.sin(2 * np.pi * 0.7 * t)
    share_b = 0.5 * tr.y - 0.3 * np.sin(2 * np.pi * 0.7 * t) + 0.1 * np.cos(3 * t)
    share_c = tr.y - share_a - share_b
    signs = {"ft_a": 1, "ft_b": -1, "ft_c": 1}
    streams = {"robot_pose": rec["robot_pose"]}
    for name, share in (("ft_a", share_a), ("ft_b", share_b), ("ft_c", share_c)):
        w = signs[name] * _in_sensor(share, MOUNTS[name][1], MOUNTS[name][0])
        streams[name] = _sensor_stream(rec["ft_robot"], w, name)
    sig = preprocess(type(rec)(streams), _config(signs), clock_offset_s=0.0)
    core = slice(300, -300)
    y = _at(sig.t_s, tr.t_s, tr.y)
    assert np.max(np.abs(sig.y[core] - y[core])) < 2e-3 * np.max(np.abs(y))
    # no sensor named ft_human: every one is summed into u_robot_r
    np.testing.assert_allclose(sig.u_robot_r, sig.y, atol=1e-12)


def test_explicit_paper_sensors_equal_the_legacy_config() -> None:
    rec, _ = synthetic_trial(np.random.default_rng(3), duration_s=2.0)
    fr = {"p_h_sh_m": [0.0, 0.03, -0.04], "q_h_sh_xyzw": [0.0, 0.0, 0.6, 0.8]}
    legacy = TrialConfig.from_mapping({"frames": fr, "sensors": {"human_sign": -1}})
    # the human sensor in r, composed here: T_r_sh = T_r_h T_h_sh
    R_r_h = Rotation.from_quat(legacy.frames.q_r_h_xyzw)
    p_r_sh = np.asarray(legacy.frames.p_r_h_m) + R_r_h.apply(fr["p_h_sh_m"])
    q_r_sh = (R_r_h * Rotation.from_quat(fr["q_h_sh_xyzw"])).as_quat()
    explicit = TrialConfig.from_mapping(
        {
            "frames": fr,
            "ft_sensors": {
                "ft_robot": {},
                "ft_human": {"sign": -1, "p_r_s_m": list(p_r_sh), "q_r_s_xyzw": list(q_r_sh)},
            },
        }
    )
    rec = rec.with_streams(ft_human=rec["ft_human"].with_values(values=-rec["ft_human"].values))
    a = preprocess(rec, legacy, clock_offset_s=0.0)
    b = preprocess(rec, explicit, clock_offset_s=0.0)
    for attr in ("y", "u_robot_r", "u_human_r", "f_human_w", "f_human_sensor"):
        np.testing.assert_allclose(getattr(a, attr), getattr(b, attr), atol=1e-9, err_msg=attr)
    assert legacy.setup_name() == "paper's two-sensor setup (ft_robot + ft_human)"


def test_missing_sensor_names_its_role(clean) -> None:
    rec, _ = clean
    with pytest.raises(MissingStreamError, match=r"ft_wrist \(an F/T sensor of the one-sensor"):
        preprocess(rec, _config({"ft_wrist": 1}), clock_offset_s=0.0)


def test_study_force_needs_a_human_sensor(clean) -> None:
    rec, _ = clean
    with pytest.raises(PreprocessError, match="needs an ft_human sensor"):
        preprocess_human_force(rec, _config({"ft_wrist": 1}))
    preprocess_human_force(rec, paper_setup())
