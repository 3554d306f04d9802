"""``rotor-ensemble modal``: text, JSON and figures."""

import json
import shutil
import subprocess

import pytest

from ensemble.cli import main


def test_modal_json(capsys):
    assert main(["modal", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    f = out["natural_frequencies_hz"]
    assert f == sorted(f) and f[0] == pytest.approx(1677.2 / 60, rel=1e-3)
    crit = out["critical_speeds_rpm"]
    assert [c["rpm"] for c in crit] == sorted(c["rpm"] for c in crit)
    fwd = [c["rpm"] for c in crit if c["whirl"] == "forward"]
    assert fwd[0] == pytest.approx(1680, rel=0.01) and fwd[1] == pytest.approx(6450, rel=0.01)
    assert {c["whirl"] for c in crit} == {"forward", "backward"}
    assert out["reduced_model"]["size"] == 19


def test_modal_text_and_figures(tmp_path, capsys):
    camp, bode = tmp_path / "campbell.png", tmp_path / "bode.png"
    assert main(["modal", "--campbell", str(camp), "--bode", str(bode), "--node", "26"]) == 0
    text = capsys.readouterr().out
    assert "1680.0 r/min  forward" in text and "6450.0 r/min  forward" in text  # as ROSS
    for p in (camp, bode):
        data = p.read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_modal_bad_rotor_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[material]\nE = 1\n\n[shaft]\nn_elements = 2\nelement_length = 0.1\n"
                   "outer_diameter = 0.01\n\n[[bearing]]\nnode = 1\n")
    assert main(["modal", "--rotor", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.toml" in err and "[material].nu: missing" in err


@pytest.mark.skipif(shutil.which("rotor-ensemble") is None, reason="console script not installed")
def test_console_script():
    r = subprocess.run(["rotor-ensemble", "modal", "--json"], capture_output=True, text=True,
                       check=True)
    assert json.loads(r.stdout)["n_dof"] == 105
