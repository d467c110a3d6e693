"""MuJoCo's warnings go to stderr, never to MUJOCO_LOG.TXT in the working directory."""
import os

import mujoco
import numpy as np

from humanoid_description.model import build_mujoco_spec


def test_an_unstable_step_writes_no_log_file(tmp_path, monkeypatch, capfd):
    monkeypatch.chdir(tmp_path)
    model = build_mujoco_spec('flat').compile()      # installs the handler
    data = mujoco.MjData(model)
    data.qpos[0] = np.nan                            # 'Nan, Inf or huge value in QPOS'
    mujoco.mj_step(model, data)
    assert not os.path.exists(tmp_path / 'MUJOCO_LOG.TXT')
    assert 'MuJoCo warning: Nan, Inf or huge value' in capfd.readouterr().err
