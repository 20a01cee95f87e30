"""Trial TOML parsing: units, defaults, and errors that name the key."""

import tomllib

import pytest

from shellgrip.rig.config import TEMPLATE, ConfigError, load_config, parse_config

from .conftest import trial_toml


def test_template_parses_with_units_in_si():
    cfg = parse_config(tomllib.loads(TEMPLATE), "template")
    d, i, f = cfg.steps
    assert (d.action, i.action, f.action) == ("deflate", "idle", "inflate")
    assert d.volume == pytest.approx(25e-6) and d.rate == pytest.approx(70e-6 / 60)
    assert d.nominal_duration == pytest.approx(25 / 70 * 60)
    assert i.duration == 5.0 and i.arm[0].pose == "lift" and i.arm[0].at == 0.5
    assert cfg.pump.diameter == pytest.approx(26.7e-3)
    assert cfg.pump.line_ending == "\r\n"
    assert cfg.safety.p_max == pytest.approx(3800.0)
    assert cfg.system.V0_system == pytest.approx(100e-6 + 5e-6 + 3.2725e-5, rel=1e-3)


def test_relative_paths_resolve_against_the_file(tmp_path):
    p = tmp_path / "t.toml"
    p.write_text(trial_toml(out="runs/a.csv", reference_trial="runs/ref.csv"))
    cfg = load_config(p)
    assert cfg.out == str(tmp_path / "runs/a.csv")
    assert cfg.reference_trial == str(tmp_path / "runs/ref.csv")


@pytest.mark.parametrize("patch,match", [
    ({"pump": {"diameter": "3 parsecs"}}, r"\[pump\]\.diameter"),
    ({"pump": {"colour": "red"}}, r"unknown key.*colour"),
    ({"step": [{"action": "jump"}]}, r"action"),
    ({"step": [{"action": "deflate", "volume": "25mL"}]}, r"rate > 0"),
    ({"step": [{"action": "idle"}]}, r"duration"),
    ({"step": [{"action": "deflate", "volume": "40mL", "rate": "70mL/min"}]},
     r"max_deflated"),
    ({"sensor": {"rate": "250Hz"}}, r"rate"),
    ({"arm": {"start": "nowhere"}}, r"start"),
])
def test_errors_name_the_key(patch, match):
    data = tomllib.loads(TEMPLATE)
    for k, v in patch.items():
        if k == "step":
            data["step"] = v
        else:
            data[k].update(v)
    with pytest.raises(ConfigError, match=match):
        parse_config(data, "t.toml")


def test_bad_toml_and_missing_file(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text("[trial\nname=")
    with pytest.raises(ConfigError, match="invalid TOML"):
        load_config(p)
    with pytest.raises(OSError, match="cannot read"):
        load_config(tmp_path / "missing.toml")
