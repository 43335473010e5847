"""inspect reads sessions and exported datasets, and writes figures and a Rerun recording."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from bimanual_gym.cli import main
from bimanual_gym.demos import views
from bimanual_gym.demos.recording import SessionRecorder, episode_paths, load_episode
from bimanual_gym.policies import ScriptedOperator
from bimanual_gym.rendering import RenderingUnavailableError

ENV_ID = "bimanual_gym/BoxPickPlace-v0"


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    directory = tmp_path_factory.mktemp("views") / "session"
    operator = ScriptedOperator(seed=0)
    env = gym.make(ENV_ID, operator=operator.myo_config())
    try:
        env = SessionRecorder(env, directory, camera="overview", width=32, height=24)
    except RenderingUnavailableError as exc:
        pytest.skip(str(exc))
    for seed, steps in ((0, 12), (1, 8)):
        obs, _ = env.reset(seed=seed)
        operator = ScriptedOperator(seed=seed)
        operator.reset(env.unwrapped)
        for _ in range(steps):
            obs, *_ = env.step(operator.act(obs))
    env.close()
    return directory


def test_a_session_reads_into_frame_rows(session):
    recording = views.open_recording(session)
    assert recording.kind == "session" and len(recording) == 2
    arrays = recording.episode(0)
    recorded = load_episode(episode_paths(session)[0])
    np.testing.assert_array_equal(arrays["action"], recorded["action"])
    np.testing.assert_array_equal(arrays["observation"], recorded["observation"][:12])
    assert arrays["frames"].shape == (12, 24, 32, 3)
    titles = [title for title, _ in views.panels(recording, arrays)]
    assert titles[:2] == ["operator channels", "stiffness (s_a; K given to the controller)"]
    assert "contact forces [N]" in titles


def test_inspect_writes_a_figure_and_an_rrd_that_rerun_reads_back(session, tmp_path, capsys):
    pytest.importorskip("matplotlib")
    rr = pytest.importorskip("rerun")
    plots, rrd = tmp_path / "plots", tmp_path / "s.rrd"
    assert main(["inspect", str(session), "--plot", str(plots), "--rerun", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert "episodes  2, 20 frames" in out and f"rerun {rrd}" in out
    import matplotlib.image

    image = matplotlib.image.imread(plots / "episode_000001.png")
    assert image.shape[0] > 500 and image.std() > 0.05

    archive = rr.dataframe.load_archive(str(rrd))
    recordings = list(archive.all_recordings())
    assert len(recordings) == 2  # one per episode
    first = next(r for r in recordings if r.recording_id().endswith("/0"))
    table = first.view(index="time", contents="/action/left/forearm_emg").select().read_all()
    emg = np.array(table.column("/action/left/forearm_emg:Scalars:scalars").to_pylist())
    recorded = load_episode(episode_paths(session)[0])
    names = views.open_recording(session).names["action"]
    cols = [i for i, n in enumerate(names) if n.startswith("left/forearm_emg/")]
    np.testing.assert_array_equal(emg, recorded["action"][:, cols])
    columns = {c.entity_path for c in first.schema().component_columns()}
    assert {"/camera/overview", "/world/left/end_effector_path", "/world/right/reference"} <= (
        columns
    )
    frames = first.view(index="frame", contents="/camera/overview").select().read_all()
    assert frames.num_rows == 12


def test_inspect_reads_an_exported_dataset(session, tmp_path, capsys):
    pytest.importorskip("lerobot")
    pytest.importorskip("matplotlib")
    from bimanual_gym.demos import lerobot_export

    root = lerobot_export.export_session(session, "local/views", tmp_path / "d", progress=False)
    plots = tmp_path / "plots"
    assert main(["inspect", str(root), "--episode", "1", "--plot", str(plots)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("LeRobot dataset") and "episodes  2, 20 frames" in out
    assert (plots / "episode_000001.png").stat().st_size > 10_000
    dataset, recorded = views.open_recording(root), views.open_recording(session)
    a, b = dataset.episode(1), recorded.episode(1, frames=False)
    np.testing.assert_array_equal(a["action"], b["action"])  # the exact float64 channels
    np.testing.assert_allclose(a["observation"], b["observation"], rtol=1e-6, atol=1e-6)
    assert a["frames"].shape == (8, 24, 32, 3)
