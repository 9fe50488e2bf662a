"""The accelerometer-bias file: what vdga writes it reads back, and what it would refuse to
read it refuses to write (one shared limit)."""

from __future__ import annotations

import numpy as np
import pytest

from vdga._errors import ConfigError
from vdga.io import read_accel_bias, write_accel_bias
from vdga.io._imu_bias import MAX_ACCEL_BIAS_M_S2


def test_round_trip_just_under_the_limit(tmp_path):
    p = tmp_path / "b.yaml"
    b = np.array([MAX_ACCEL_BIAS_M_S2 - 1e-6, -0.03, 0.02])
    write_accel_bias(p, b, sigma_m_s2=[0.003, 0.003, 0.004], source="test")
    bias, sigma = read_accel_bias(p)
    np.testing.assert_array_equal(bias, b)
    np.testing.assert_array_equal(sigma, [0.003, 0.003, 0.004])
    assert [q.name for q in tmp_path.iterdir()] == ["b.yaml"]  # no temporary left


@pytest.mark.parametrize("b", [(5.0, 0.0, 0.0), (0.0, -MAX_ACCEL_BIAS_M_S2 - 1e-6, 0.0)])
def test_over_the_limit_is_refused_by_both(tmp_path, b):
    p = tmp_path / "b.yaml"
    p.write_text("accelerometer_bias_m_s2: [0.01, 0.02, 0.03]\n")
    with pytest.raises(ConfigError, match=r"b\.yaml: bias .* exceeds 2\.0 m/s\^2.*not mg or g"):
        write_accel_bias(p, b)
    # Nothing written: the older file is intact and still reads.
    np.testing.assert_array_equal(read_accel_bias(p)[0], [0.01, 0.02, 0.03])
    assert [q.name for q in tmp_path.iterdir()] == ["b.yaml"]
    p.write_text(f"accelerometer_bias_m_s2: {list(b)}\n")
    with pytest.raises(ConfigError, match=r"exceeds 2\.0 m/s\^2"):
        read_accel_bias(p)


def test_not_a_mapping_message_is_grammatical(tmp_path):
    from vdga.io import read_mount, read_target

    p = tmp_path / "list.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match=r"list\.yaml: an accelerometer-bias file must be a YAML"):
        read_accel_bias(p)
    with pytest.raises(ConfigError, match=r"list\.yaml: a mount calibration file must be a YAML"):
        read_mount(p)
    with pytest.raises(ConfigError, match=r"list\.yaml: a target file must be a YAML mapping"):
        read_target(p)
