"""``phri simulate trial`` + ``phri estimate`` on every setup, and the missing-role error."""

from __future__ import annotations

import json
from pathlib import Path

from typer.testing import CliRunner

from cli.main import app
from phri_analysis.simulate import read_truth

REPO = Path(__file__).resolve().parents[2]
WRIST = REPO / "data" / "configs" / "wrist_setup.toml"
runner = CliRunner()


def _run(*args: object) -> object:
    return runner.invoke(app, [str(a) for a in args])


def test_wrist_setup_simulated_and_estimated(tmp_path: Path) -> None:
    bag = tmp_path / "wrist.bag"
    res = _run("simulate", "trial", bag, "--format", "bag", "--duration", "4", "--config", WRIST)
    assert res.exit_code == 0, res.output
    out = tmp_path / "est.json"
    res = _run("estimate", bag, "--config", WRIST, "--json", out)
    assert res.exit_code == 0, res.output
    est = json.loads(out.read_text())
    truth = read_truth(tmp_path / "truth.json")
    assert abs(est["mass_kg"] - truth.theta[0]) / truth.theta[0] < 2e-3
    assert max(abs(c - t) for c, t in zip(est["com_m"], truth.body.com_m, strict=True)) < 1e-3


def test_estimate_names_the_missing_role_setup_and_method(tmp_path: Path) -> None:
    bag = tmp_path / "wrist.mcap"
    assert _run("simulate", "trial", bag, "--duration", "1", "--config", WRIST).exit_code == 0
    out = tmp_path / "est.json"
    res = _run("estimate", bag, "--method", "ols", "--json", out)  # the paper's config
    assert res.exit_code == 2
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    for word in (
        "method ols",
        "paper's two-sensor setup (ft_robot + ft_human)",
        "F/T sensor ft_human (topic /ft/human",
        "/wrist/ft",  # what is there instead
    ):
        assert word in lines[0]
    assert not out.exists()


def _one_error(res: object, *words: str) -> str:
    assert res.exit_code == 2, res.output
    lines = res.output.strip().splitlines()
    assert len(lines) == 1, res.output
    assert lines[0].startswith("error: ")
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def _setup(tmp_path: Path, name: str) -> Path:
    folder = tmp_path / name
    res = _run("simulate", "setup", name, folder, "--duration", "2")
    assert res.exit_code == 0, res.output
    return folder


def test_tf_and_joints_setups_estimate(tmp_path: Path) -> None:
    for name in ("tf", "joints"):
        folder = _setup(tmp_path, name)
        out = tmp_path / f"{name}.json"
        res = _run(
            "estimate", folder / "trial.mcap", "--config", folder / "setup.toml", "--json", out
        )
        assert res.exit_code == 0, res.output
        truth = read_truth(folder / "truth.json")
        assert abs(json.loads(out.read_text())["mass_kg"] - truth.theta[0]) < 0.01 * truth.theta[0]


def test_bad_urdf_and_joint_names_one_error_line(tmp_path: Path) -> None:
    folder = _setup(tmp_path, "joints")
    trial, cfg, urdf = folder / "trial.mcap", folder / "setup.toml", folder / "arm6.urdf"
    out = tmp_path / "est.json"
    good = urdf.read_text()
    urdf.write_text(good.replace("</robot>", ""))
    _one_error(_run("estimate", trial, "--config", cfg, "--json", out), "arm6.urdf", "URDF")
    urdf.write_text("this is not a URDF")
    _one_error(_run("estimate", trial, "--config", cfg, "--json", out), "does not parse")
    urdf.write_text(good.replace('"wrist_3_joint"', '"joint_6"'))
    _one_error(
        _run("estimate", trial, "--config", cfg, "--json", out),
        "JointState names",
        "joint_6",
        "do not match",
    )
    urdf.write_text(good)
    cfg.write_text(cfg.read_text().replace('child_frame = "grasp"', 'child_frame = "tool0"'))
    _one_error(
        _run("estimate", trial, "--config", cfg, "--json", out), "no link 'tool0'", "links:"
    )
    assert not out.exists()


def test_tf_chain_missing_edge_one_error_line(tmp_path: Path) -> None:
    from phri_analysis.config import load_config
    from phri_analysis.io import read_recording, write_recording

    folder = _setup(tmp_path, "tf")
    cfg = load_config(folder / "setup.toml")
    rec = read_recording(folder / "trial.mcap", cfg, require=())
    cut = type(rec)(
        {k: v for k, v in rec.streams.items() if k != "tf:base_link->tool0"}, rec.metadata
    )
    broken = write_recording(cut, tmp_path / "cut.mcap", fmt="mcap", config=cfg)
    out = tmp_path / "est.json"
    _one_error(
        _run("estimate", broken, "--config", folder / "setup.toml", "--json", out),
        "TF chain world -> grasp: missing edge",
        "'tool0'",
        "frames in the recording: base_link, camera_link, grasp, tool0, world",
    )
    assert not out.exists()
