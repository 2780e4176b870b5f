"""The examples run (in their quick modes) and write real PNG files; the overhead benchmark
holds Python's cost per row within 3x the library's from 256 rows on."""

import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
MATERIALS = Path(__file__).resolve().parents[2] / "materials"


def run(*args):
    out = subprocess.run([sys.executable, *map(str, args)], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def is_png(p):
    data = Path(p).read_bytes()
    return data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


@pytest.mark.parametrize("material", ["coated_conductor.json", "three_interfaces.json"])
def test_polar_lobe(tmp_path, material):
    png = tmp_path / "lobe.png"
    text = run(EXAMPLES / "polar_lobe.py", MATERIALS / material, "--quick", "--out", png)
    assert is_png(png)
    for est in ("unidirectional", "bidirectional", "approximate"):
        assert f"{est}: peak f" in text, text


def test_polar_lobe_leaves_out_what_an_estimator_refuses(tmp_path):
    # A smooth coat: the bidirectional estimator refuses it, the others draw it.
    m = tmp_path / "smooth.json"
    m.write_text('{"layers": [{"interface": "dielectric", "ior": 1.5, "alpha": 0},'
                 ' {"medium": {"thickness": 1, "sigma_t": 1, "albedo": 0.8, "g": 0}},'
                 ' {"interface": "diffuse", "albedo": 0.5}]}')
    png = tmp_path / "lobe.png"
    text = run(EXAMPLES / "polar_lobe.py", m, "--quick", "--out", png)
    assert "bidirectional: left out (UNSUPPORTED" in text and is_png(png)


def test_error_vs_time(tmp_path):
    png = tmp_path / "evt.png"
    text = run(EXAMPLES / "error_vs_time.py", "--quick", "--out", png)
    assert is_png(png)
    assert "approximate          1" in text and "unidirectional      16" in text, text


def test_overhead_within_3x():
    text = run(EXAMPLES / "overhead.py", "--quick", "--max-ratio", "3", "--at", "256")
    assert "worst ratio at N >= 256" in text
